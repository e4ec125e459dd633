"""The SOLO12 URDF from the `example-robot-data` package, with the real limits.

The package ships the URDF with placeholder limits (+-10 rad, 1000 N m, 1000
rad/s) and `package://` mesh paths only a ROS resource resolver understands.
`solo12_urdf_text()` returns the same robot with the limits of
`solo12_description.constants`, absolute mesh paths (MuJoCo and PyBullet open
them as files) and, by default, each foot's collision mesh replaced by a
sphere of FOOT_RADIUS_M: the sphere matches the foot mesh and costs a
fraction of a mesh contact. The file itself is never copied into this repo.
"""

from __future__ import annotations

import importlib.metadata
import xml.etree.ElementTree as ET
from pathlib import Path

from solo12_description import constants as C

DISTRIBUTION = "example-robot-data"
# Layout of the cmeel wheel: everything sits under site-packages/cmeel.prefix.
SHARE_RELPATH = Path("cmeel.prefix") / "share" / "example-robot-data"
SOLO12_URDF_RELPATH = Path("robots") / "solo_description" / "robots" / "solo12.urdf"
PACKAGE_URI_PREFIX = "package://example-robot-data/"
INSTALL_HINT = "run `make setup` or `pip install example-robot-data==6.0.0`"


class RobotModelNotFound(RuntimeError):
    """The SOLO12 URDF could not be found; the message says how to fix it."""


def _share_from_ament_index() -> Path | None:
    # The apt route: ros-jazzy-example-robot-data registers itself in the ament index.
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        return None
    try:
        return Path(get_package_share_directory(DISTRIBUTION))
    except PackageNotFoundError:
        return None


def example_robot_data_share(share_dir: Path | None = None) -> Path:
    """share/example-robot-data of the installed wheel or ROS package (or `share_dir`, for tests)."""
    if share_dir is None:
        try:
            dist = importlib.metadata.distribution(DISTRIBUTION)
            share_dir = Path(str(dist.locate_file(SHARE_RELPATH)))
        except importlib.metadata.PackageNotFoundError:
            share_dir = _share_from_ament_index()
        if share_dir is None:
            raise RobotModelNotFound(f"{DISTRIBUTION} is not installed; {INSTALL_HINT}")
    return Path(share_dir).resolve()


def solo12_urdf_path(share_dir: Path | None = None) -> Path:
    """Path of the SOLO12 URDF, or RobotModelNotFound with the fix in its message."""
    path = example_robot_data_share(share_dir) / SOLO12_URDF_RELPATH
    if not path.is_file():
        raise RobotModelNotFound(f"{DISTRIBUTION} is not installed (no {path}); {INSTALL_HINT}")
    return path


def _absolute_mesh_path(filename: str, share_dir: Path) -> str:
    if filename.startswith(PACKAGE_URI_PREFIX):
        return str(share_dir / filename[len(PACKAGE_URI_PREFIX) :])
    return filename


def _set_joint_limits(robot: ET.Element) -> None:
    joints = {j.get("name"): j for j in robot.findall("joint")}
    missing = [name for name in C.JOINT_NAMES if name not in joints]
    if missing:
        raise RobotModelNotFound(f"the SOLO12 URDF lacks joints {missing}; reinstall: {INSTALL_HINT}")
    for i, name in enumerate(C.JOINT_NAMES):
        limit = joints[name].find("limit")
        if limit is None:
            limit = ET.SubElement(joints[name], "limit")
        limit.set("lower", repr(float(C.JOINT_LOWER_LIMITS[i])))
        limit.set("upper", repr(float(C.JOINT_UPPER_LIMITS[i])))
        limit.set("effort", repr(float(C.TORQUE_LIMIT_NM)))
        limit.set("velocity", repr(float(C.MAX_JOINT_VELOCITY_RAD_S)))
    # The fixed ankle joints carry the same placeholder limits; they mean nothing
    # on a fixed joint, so drop them rather than leave 1000 N m in the file.
    for joint in joints.values():
        if joint.get("type") == "fixed":
            for limit in joint.findall("limit"):
                joint.remove(limit)


def _sphere_feet(robot: ET.Element) -> None:
    links = {link.get("name"): link for link in robot.findall("link")}
    for foot in C.FOOT_NAMES:
        link = links.get(foot)
        if link is None:
            raise RobotModelNotFound(f"the SOLO12 URDF lacks link {foot}; reinstall: {INSTALL_HINT}")
        for collision in link.findall("collision"):
            link.remove(collision)
        # Centred on the foot frame: the foot mesh spans +-0.016 m in x and z there.
        collision = ET.SubElement(link, "collision", name=foot)
        ET.SubElement(collision, "origin", xyz="0 0 0", rpy="0 0 0")
        geometry = ET.SubElement(collision, "geometry")
        ET.SubElement(geometry, "sphere", radius=repr(float(C.FOOT_RADIUS_M)))


# Shank (lower leg) collision as a capsule for PyBullet: along the leg from the
# knee to just above the foot sphere. PyBullet collides the shank meshes with a
# heightfield at 1.7-6.8 ms a step (they sit 4 mm above the ground when
# standing); the capsule costs a fraction of that and the foot sphere still
# makes every ground contact of a standing or walking leg.
SHANK_CAPSULE_RADIUS_M = 0.010
SHANK_CAPSULE_TOP_Z_M = -0.015  # below the knee axis, in the shank frame
SHANK_CAPSULE_BOTTOM_Z_M = -0.135  # the foot sphere's top is at -0.144


def _capsule_shanks(robot: ET.Element) -> None:
    links = {link.get("name"): link for link in robot.findall("link")}
    ankles = {
        j.find("parent").get("link"): j
        for j in robot.findall("joint")
        if j.get("name", "").endswith("_ANKLE")
    }
    for shank in C.SHANK_LINKS:
        link = links.get(shank)
        if link is None or shank not in ankles:
            raise RobotModelNotFound(
                f"the SOLO12 URDF lacks link {shank} or its ankle; reinstall: {INSTALL_HINT}"
            )
        # The shank's lateral offset is the ankle joint's y (0.008 m on the left legs, mirrored on the right).
        ankle_y = float(ankles[shank].find("origin").get("xyz").split()[1])
        for collision in link.findall("collision"):
            link.remove(collision)
        length = SHANK_CAPSULE_TOP_Z_M - SHANK_CAPSULE_BOTTOM_Z_M
        centre_z = 0.5 * (SHANK_CAPSULE_TOP_Z_M + SHANK_CAPSULE_BOTTOM_Z_M)
        collision = ET.SubElement(link, "collision", name=shank)
        ET.SubElement(collision, "origin", xyz=f"0 {ankle_y!r} {centre_z!r}", rpy="0 0 0")
        geometry = ET.SubElement(collision, "geometry")
        # PyBullet's URDF capsule: axis along z, `length` of the cylindrical part.
        ET.SubElement(geometry, "capsule", radius=repr(SHANK_CAPSULE_RADIUS_M), length=repr(length))


def solo12_urdf_tree(
    sphere_feet: bool = True, share_dir: Path | None = None, capsule_shanks: bool = False
) -> ET.ElementTree:
    """The edited URDF as an ElementTree (see module docstring); capsule shanks are PyBullet-only."""
    share = example_robot_data_share(share_dir)
    tree = ET.parse(solo12_urdf_path(share))
    robot = tree.getroot()
    for mesh in robot.iter("mesh"):
        mesh.set("filename", _absolute_mesh_path(mesh.get("filename", ""), share))
    _set_joint_limits(robot)
    if sphere_feet:
        _sphere_feet(robot)
    if capsule_shanks:
        _capsule_shanks(robot)
    return tree


def solo12_urdf_text(
    sphere_feet: bool = True, share_dir: Path | None = None, capsule_shanks: bool = False
) -> str:
    """The SOLO12 URDF with real joint limits, absolute mesh paths and (by default) sphere feet."""
    tree = solo12_urdf_tree(sphere_feet=sphere_feet, share_dir=share_dir, capsule_shanks=capsule_shanks)
    return ET.tostring(tree.getroot(), encoding="unicode", xml_declaration=True)
