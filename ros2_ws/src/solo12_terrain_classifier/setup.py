from glob import glob

from setuptools import find_packages, setup

PACKAGE = "solo12_terrain_classifier"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    # Evaluation courses ship inside the module (courses.py reads them next to itself)
    # and under share/ for tools that look there.
    # The learned classifier's weights ship inside the module too (learned_classifier.py).
    package_data={PACKAGE: ["courses/*.yaml", "weights/*.npz"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob("config/*.yaml")),
        ("share/" + PACKAGE + "/courses", glob(PACKAGE + "/courses/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="SOLO12 stack developers",
    maintainer_email="dev@solo12-stack.org",
    description=(
        "Terrain generator, height-map sampler and terrain classifier (rule and learned),"
        " with heightmap_node and classifier_node."
    ),
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "heightmap_node = solo12_terrain_classifier.heightmap_node:main",
            "classifier_node = solo12_terrain_classifier.classifier_node:main",
        ],
    },
)
