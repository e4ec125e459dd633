"""Put the ROS-free cores on the venv's path, straight from source.

training/, the benchmarks and the unit tests import the same modules the ROS
nodes run (observation spec, PD law, terrain, robot constants). A .pth file in
the venv makes `import solo12_policy` resolve to ros2_ws/src/solo12_policy
without sourcing ROS; nodes started from the colcon install use the installed
copy, which colcon builds from these same files.
"""

import site
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def main() -> None:
    src = REPO / "ros2_ws" / "src"
    paths = [str(REPO)] + sorted(str(p) for p in src.iterdir() if (p / "package.xml").exists())
    target = Path(site.getsitepackages()[0]) / "solo12_sources.pth"
    target.write_text("\n".join(paths) + "\n")
    print(f"wrote {target} ({len(paths)} paths)", file=sys.stderr)


if __name__ == "__main__":
    main()
