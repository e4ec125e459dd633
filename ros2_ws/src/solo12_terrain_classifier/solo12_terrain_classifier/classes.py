"""Terrain classes: what the classifier outputs and the reward tables key on.

The generator labels every heightfield cell with one of these (ground truth);
the classifiers infer one from a height map. Stepping stones and discrete
obstacles count as `rough`: the rewards treat them alike.
"""

TERRAIN_CLASSES = ("flat", "slope", "rough", "stairs", "trench", "bridge")
CLASS_ID = {name: i for i, name in enumerate(TERRAIN_CLASSES)}
FLAT, SLOPE, ROUGH, STAIRS, TRENCH, BRIDGE = range(len(TERRAIN_CLASSES))

# Terrain types of the training matrix's columns, with the paper code's proportions
# (sandorfelber/legged_gym, legged_gym/envs/solo12/solo12_config.py; gaps there at 0 are left
# out); `flat` appears in evaluation courses.
TERRAIN_TYPES = (
    "flat",
    "smooth_slope",
    "rough_slope",
    "stairs_up",
    "stairs_down",
    "discrete_obstacles",
    "stepping_stones",
    "trench",
    "bridge",
)
TYPE_PROPORTIONS = {
    "smooth_slope": 0.10,
    "rough_slope": 0.10,
    "stairs_up": 0.10,
    "stairs_down": 0.10,
    "discrete_obstacles": 0.10,
    "stepping_stones": 0.10,
    "trench": 0.25,
    "bridge": 0.15,
}
CLASS_OF_TYPE = {
    "flat": "flat",
    "smooth_slope": "slope",
    "rough_slope": "rough",
    "stairs_up": "stairs",
    "stairs_down": "stairs",
    "discrete_obstacles": "rough",
    "stepping_stones": "rough",
    "trench": "trench",
    "bridge": "bridge",
}
