from glob import glob

from setuptools import find_packages, setup

PACKAGE = "solo12_hardware"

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
    description="SOLO12 hardware driver: hardware_node on ODRI, or on a PyBullet stand-in for the drivers.",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "hardware_node = solo12_hardware.hardware_node:main",
        ],
    },
)
