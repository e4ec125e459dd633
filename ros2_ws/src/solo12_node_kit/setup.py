from setuptools import find_packages, setup

PACKAGE = "solo12_node_kit"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", ["config/fastdds_udp_loopback.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="SOLO12 stack developers",
    maintainer_email="dev@solo12-stack.org",
    description=(
        "What every node of the SOLO12 stack is built with: run_node and its executor, stop signals, "
        "parameters, the topic QoS of docs/interfaces.md, real-time scheduling and the fixed-rate loop."
    ),
    license="BSD-3-Clause",
)
