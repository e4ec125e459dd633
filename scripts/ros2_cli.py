"""`ros2 run` for the wheels route, where there is no ros2cli: run through ./scripts/ros2.

    ./scripts/ros2 run [--prefix CMD] PKG EXE [ARGS ...]   e.g. ... --ros-args -p policy:=DIR
    ./scripts/ros2 pkg executables [PKG]
    ./scripts/ros2 pkg list | prefix PKG

An executable is found the way ros2cli's `ros2 run` finds it: the package's prefix
from the ament index (ament_index_python, so the first AMENT_PREFIX_PATH entry
that lists it), then every executable file under PREFIX/lib/PKG (folders starting
with '.' skipped) whose name is EXE. It then replaces this process (exec), so
Ctrl-C and the exit code are the executable's own. An unknown package or
executable is one line listing what exists, exit 1; any other ros2 verb is one
line saying this is not ros2cli, exit 2.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

from ament_index_python.packages import (
    PackageNotFoundError,
    get_package_prefix,
    get_packages_with_prefixes,
)

VERBS = ("run", "pkg")


class LookupFailed(RuntimeError):
    """One line: what was asked for and what exists."""


def package_prefix(package: str) -> Path:
    try:
        return Path(get_package_prefix(package))
    except (PackageNotFoundError, ValueError):  # ValueError: a name that can't be a package
        known = ", ".join(packages_with_executables()) or "none (run `make setup`)"
        raise LookupFailed(f"package {package!r} not found; packages with executables: {known}") from None


def executables(package: str) -> list[Path]:
    """Every executable file under <prefix>/lib/<package>, in ros2cli's order."""
    found = []
    for dirpath, dirnames, filenames in os.walk(package_prefix(package) / "lib" / package):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        for name in sorted(filenames):
            path = Path(dirpath) / name
            if os.access(path, os.X_OK):
                found.append(path)
    return found


def packages_with_executables() -> list[str]:
    names = []
    for package, prefix in sorted(get_packages_with_prefixes().items()):
        lib = Path(prefix) / "lib" / package
        if lib.is_dir() and any(os.access(p, os.X_OK) for p in lib.rglob("*") if p.is_file()):
            names.append(package)
    return names


def executable_path(package: str, executable: str) -> Path:
    paths = [p for p in executables(package) if p.name == executable]
    if not paths:
        names = ", ".join(sorted({p.name for p in executables(package)})) or "none"
        raise LookupFailed(f"no executable {executable!r} in package {package!r}; it has: {names}")
    if len(paths) > 1:
        raise LookupFailed(f"several executables {executable!r} in {package!r}: {', '.join(map(str, paths))}")
    return paths[0]


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="ros2", description="ros2 run for the wheels route (no ros2cli)")
    verbs = parser.add_subparsers(dest="verb", required=True, metavar="{run,pkg}")
    run = verbs.add_parser("run", help="run a package's executable")
    run.add_argument("--prefix", help="command put before the executable, e.g. 'gdb -ex run --args'")
    run.add_argument("package_name")
    run.add_argument("executable_name")
    run.add_argument("argv", nargs=argparse.REMAINDER, help="arguments for the executable")
    pkg = verbs.add_parser("pkg", help="packages in the ament index")
    pkg_verbs = pkg.add_subparsers(dest="pkg_verb", required=True, metavar="{list,executables,prefix}")
    pkg_verbs.add_parser("list")
    listing = pkg_verbs.add_parser("executables")
    listing.add_argument("package_name", nargs="?")
    prefix = pkg_verbs.add_parser("prefix")
    prefix.add_argument("package_name")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and not argv[0].startswith("-") and argv[0] not in VERBS:
        print(
            f"ros2 {argv[0]}: not here: the wheels route has no ros2cli, only `ros2 run` and `ros2 pkg` "
            "(ROS 2 from apt has them all)",
            file=sys.stderr,
        )
        return 2
    args = parse_args(argv)
    try:
        if args.verb == "run":
            path = executable_path(args.package_name, args.executable_name)
            command = (shlex.split(args.prefix) if args.prefix else []) + [str(path), *args.argv]
            sys.stdout.flush()
            try:
                os.execvp(command[0], command)
            except OSError as exc:
                print(f"ros2 run: cannot run {command[0]}: {exc.strerror}", file=sys.stderr)
                return 1
        if args.pkg_verb == "list":
            print("\n".join(sorted(get_packages_with_prefixes())))
        elif args.pkg_verb == "prefix":
            print(package_prefix(args.package_name))
        else:
            names = [args.package_name] if args.package_name else packages_with_executables()
            for package in names:
                for path in executables(package):
                    print(f"{package} {path.name}")
    except LookupFailed as exc:
        print(f"ros2 {args.verb}: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
