"""Where the shipped policy bundle lives when the `policy` parameter is left empty.

Looked up in this order, first existing directory wins:
1. <share of solo12_policy>/policies/solo12_flat (an install that copies the bundle there);
2. policies/solo12_flat in the nearest ancestor directory of this file, which finds the
   repository's policies/ both from the source tree and from ros2_ws/install/... (the
   workspace sits inside the repository);
3. policies/solo12_flat under the current directory.
"""

from __future__ import annotations

from pathlib import Path

SHIPPED_POLICY = Path("policies") / "solo12_flat"


def candidate_dirs() -> list[Path]:
    candidates: list[Path] = []
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            candidates.append(Path(get_package_share_directory("solo12_policy")) / SHIPPED_POLICY)
        except (PackageNotFoundError, OSError):  # OSError: no AMENT_PREFIX_PATH (ROS not sourced)
            pass
    except ImportError:  # ROS-free use (training, unit tests)
        pass
    candidates += [parent / SHIPPED_POLICY for parent in Path(__file__).resolve().parents]
    candidates.append(Path.cwd() / SHIPPED_POLICY)
    return candidates


def default_policy_dir() -> Path:
    """The shipped bundle's directory; the first candidate if none exists (load_bundle then says so)."""
    candidates = candidate_dirs()
    for path in candidates:
        if path.is_dir():
            return path
    return candidates[-1]
