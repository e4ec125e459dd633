from setuptools import find_packages, setup

PACKAGE = "solo12_teleop"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="SOLO12 stack developers",
    maintainer_email="dev@solo12-stack.org",
    description=(
        "Keyboard teleop for SOLO12: geometry_msgs/Twist on cmd_vel at a fixed rate, within the"
        " policy bundle's command ranges."
    ),
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "teleop_keyboard = solo12_teleop.teleop_node:main",
        ],
    },
)
