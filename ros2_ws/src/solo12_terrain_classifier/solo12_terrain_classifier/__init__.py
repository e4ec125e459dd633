"""Terrain generator, height-map sampler and terrain classifier (rule and learned), with heightmap_node and classifier_node."""
