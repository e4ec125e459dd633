from setuptools import find_packages, setup

PACKAGE = "solo12_pd_bridge"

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
    description="Safety state machine, PD bridge node, the /joint_commands codec and command acceptance.",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "pd_bridge_node = solo12_pd_bridge.pd_bridge_node:main",
        ],
    },
)
