from glob import glob

from setuptools import find_packages, setup

PACKAGE = "solo12_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob("config/*.yaml")),
        ("share/" + PACKAGE + "/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="SOLO12 stack developers",
    maintainer_email="dev@solo12-stack.org",
    description=(
        "PyBullet simulation node for SOLO12 on generated terrain and evaluation courses,"
        " bringup launcher and launch file."
    ),
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "bringup = solo12_sim.bringup:main",
            "sim_node = solo12_sim.sim_node:main",
        ],
    },
)
