"""The height maps both classifiers accept: one check, below the classifiers and their interface.

classifier.py (the interface, `make_classifier`) imports the classifiers; they import
this module, not classifier.py, so the package has no import cycle.
"""

from __future__ import annotations

import numpy as np
from solo12_description.constants import HEIGHT_MAP_SHAPE, HEIGHT_MAP_SIZE


def check_height_maps(height_maps_m: np.ndarray) -> np.ndarray:
    """The maps as a float (N, 693) array, or a ValueError that says what is wrong.

    Accepts (N, 693) or (N, 33, 21). Non-finite values are refused rather than
    classified: a NaN in a map means the sampler or the message is broken, and
    any class we returned for it would be a guess.
    """
    maps = np.asarray(height_maps_m)
    if maps.ndim == 3 and maps.shape[1:] == HEIGHT_MAP_SHAPE:
        maps = maps.reshape(maps.shape[0], HEIGHT_MAP_SIZE)
    if maps.ndim != 2 or maps.shape[1] != HEIGHT_MAP_SIZE:
        raise ValueError(
            f"height maps must have shape (N, {HEIGHT_MAP_SIZE}) or (N, {HEIGHT_MAP_SHAPE[0]}, "
            f"{HEIGHT_MAP_SHAPE[1]}); got {maps.shape}"
        )
    if not np.issubdtype(maps.dtype, np.floating):
        maps = maps.astype(np.float64)
    # One reduction instead of an elementwise isfinite pass: a row sum is finite iff every
    # value is (NaN and inf propagate; only heights near 1e38 could overflow to inf).
    if not np.isfinite(maps.sum(axis=1)).all():
        bad_rows = np.flatnonzero(~np.isfinite(maps).all(axis=1))
        raise ValueError(
            f"height maps contain non-finite values in {bad_rows.size} of {maps.shape[0]} maps "
            f"(first rows {bad_rows[:5].tolist()})"
        )
    return maps
