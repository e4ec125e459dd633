"""The `height_map` topic's encoding (docs/interfaces.md), both ways, without importing ROS.

sensor_msgs/Image, encoding 32FC1, height = 33 rows (x from -0.8 to +0.8 m,
forward), width = 21 columns (y from -0.5 to +0.5 m, left), row-major, so the
flat index is ix * 21 + iy, exactly the sampler's order; values are absolute
terrain heights (m); header.frame_id `base_yaw`. The functions work on any
object with the Image fields (duck typing), so the nodes and their users (the
policy node) share one codec and unit tests need no ROS.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from solo12_description.constants import HEIGHT_MAP_SHAPE, HEIGHT_MAP_SIZE

HEIGHT_MAP_ENCODING = "32FC1"
HEIGHT_MAP_FRAME_ID = "base_yaw"
_BYTES_PER_VALUE = 4


class HeightMapMessageError(ValueError):
    """A height_map message that cannot be used; the text says why."""


def fill_height_map_image(image: Any, heights_m: np.ndarray) -> Any:
    """Write 693 heights (m) into an Image's fields (not the header); returns the image."""
    heights = np.asarray(heights_m, dtype="<f4").reshape(-1)
    if heights.size != HEIGHT_MAP_SIZE:
        raise ValueError(f"a height map has {HEIGHT_MAP_SIZE} values, got {heights.size}")
    image.height, image.width = HEIGHT_MAP_SHAPE
    image.encoding = HEIGHT_MAP_ENCODING
    image.is_bigendian = 0
    image.step = HEIGHT_MAP_SHAPE[1] * _BYTES_PER_VALUE
    image.data = heights.tobytes()
    return image


def decode_height_map_image(image: Any) -> np.ndarray:
    """(693,) float32 heights (m) of an Image, or HeightMapMessageError saying what is wrong."""
    if image.encoding != HEIGHT_MAP_ENCODING:
        raise HeightMapMessageError(f"encoding {image.encoding!r}, expected {HEIGHT_MAP_ENCODING!r}")
    if (image.height, image.width) != HEIGHT_MAP_SHAPE:
        raise HeightMapMessageError(
            f"size {image.height} rows x {image.width} columns, "
            f"expected {HEIGHT_MAP_SHAPE[0]} x {HEIGHT_MAP_SHAPE[1]}"
        )
    row_bytes = HEIGHT_MAP_SHAPE[1] * _BYTES_PER_VALUE
    if image.step != row_bytes:
        raise HeightMapMessageError(f"step {image.step} bytes, expected {row_bytes} (no row padding)")
    data = bytes(image.data)
    if len(data) != HEIGHT_MAP_SIZE * _BYTES_PER_VALUE:
        raise HeightMapMessageError(f"{len(data)} data bytes, expected {HEIGHT_MAP_SIZE * _BYTES_PER_VALUE}")
    heights = np.frombuffer(data, dtype=">f4" if image.is_bigendian else "<f4").astype(np.float32)
    bad = np.flatnonzero(~np.isfinite(heights))
    if bad.size:
        raise HeightMapMessageError(f"{bad.size} non-finite heights (first at index {int(bad[0])})")
    return heights
