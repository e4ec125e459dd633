"""Terrain generator, height-map sampler, terrain classifiers; heightmap_node and classifier_node."""
