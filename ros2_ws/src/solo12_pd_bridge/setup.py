from glob import glob

from setuptools import find_packages, setup

PACKAGE = "solo12_pd_bridge"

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
    description="PD law, safety state machine and PD bridge node; SOLO12 hardware driver on ODRI.",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "pd_bridge_node = solo12_pd_bridge.pd_bridge_node:main",
            "hardware_node = solo12_pd_bridge.hardware_node:main",
        ],
    },
)
