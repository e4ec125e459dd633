from glob import glob

from setuptools import find_packages, setup

PACKAGE = "solo12_policy"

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
    description="Observation spec, policy bundle loader and the 100 Hz policy node for SOLO12.",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "policy_node = solo12_policy.policy_node:main",
        ],
    },
)
