from glob import glob

from setuptools import find_packages, setup

PACKAGE = "solo12_description"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="SOLO12 stack developers",
    maintainer_email="dev@solo12-stack.org",
    description=(
        "SOLO12 robot model generated from example-robot-data for MuJoCo and PyBullet, "
        "and the robot constants every other package imports."
    ),
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "description_node = solo12_description.description_node:main",
        ],
    },
)
