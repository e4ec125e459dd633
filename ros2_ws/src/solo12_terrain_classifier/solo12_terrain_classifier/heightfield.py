"""A terrain heightfield: heights on a regular grid plus a ground-truth class per cell.

Conventions (shared by the generator, the courses, the height-map sampler and
the MuJoCo/PyBullet loaders):

- `heights_m[ix, iy]` is the terrain height (m) at the grid *vertex*
  (origin_x + ix * cell, origin_y + iy * cell): x runs along rows, y along
  columns. Between vertices the surface is bilinear. MuJoCo and PyBullet
  heightfields are vertex grids too, so the same array loads unchanged.
- `labels[ix, iy]` is the class id (index into classes.TERRAIN_CLASSES) of the
  terrain feature at that vertex.
- Queries outside the grid clamp to the nearest edge vertex: the terrain is
  taken to continue level beyond its border. This keeps a robot that walks off
  a course on defined ground instead of a NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from solo12_terrain_classifier.classes import TERRAIN_CLASSES


@dataclass(frozen=True)
class HeightField:
    """Heights (m, float32) and class labels (uint8) on a vertex grid; arrays are made read-only."""

    heights_m: np.ndarray
    cell_size_m: float
    origin_xy_m: tuple[float, float]
    labels: np.ndarray

    def __post_init__(self) -> None:
        heights = np.asarray(self.heights_m, dtype=np.float32)
        labels = np.asarray(self.labels, dtype=np.uint8)
        if heights.ndim != 2 or heights.shape[0] < 2 or heights.shape[1] < 2:
            raise ValueError(f"heights_m must be a 2-D array of at least 2 x 2, got shape {heights.shape}")
        if labels.shape != heights.shape:
            raise ValueError(f"labels shape {labels.shape} differs from heights shape {heights.shape}")
        if not np.all(np.isfinite(heights)):
            raise ValueError("heights_m contains NaN or inf")
        if labels.size and int(labels.max()) >= len(TERRAIN_CLASSES):
            raise ValueError(
                f"labels hold class id {int(labels.max())}; valid ids are 0..{len(TERRAIN_CLASSES) - 1}"
            )
        cell = float(self.cell_size_m)
        if not np.isfinite(cell) or cell <= 0.0:
            raise ValueError(f"cell_size_m must be positive, got {self.cell_size_m}")
        origin = (float(self.origin_xy_m[0]), float(self.origin_xy_m[1]))
        heights.setflags(write=False)
        labels.setflags(write=False)
        object.__setattr__(self, "heights_m", heights)
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "cell_size_m", cell)
        object.__setattr__(self, "origin_xy_m", origin)

    # --- geometry -----------------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, int]:
        """(number of vertices along x, along y)."""
        return self.heights_m.shape  # type: ignore[return-value]

    @property
    def bounds_m(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the vertex grid, world frame (m)."""
        nx, ny = self.shape
        x0, y0 = self.origin_xy_m
        return (x0, x0 + (nx - 1) * self.cell_size_m, y0, y0 + (ny - 1) * self.cell_size_m)

    @property
    def size_m(self) -> tuple[float, float]:
        """Extent (m) along x and y."""
        x_min, x_max, y_min, y_max = self.bounds_m
        return (x_max - x_min, y_max - y_min)

    @property
    def center_xy_m(self) -> tuple[float, float]:
        x_min, x_max, y_min, y_max = self.bounds_m
        return (0.5 * (x_min + x_max), 0.5 * (y_min + y_max))

    @property
    def height_range_m(self) -> tuple[float, float]:
        """(min, max) height over the whole field."""
        return (float(self.heights_m.min()), float(self.heights_m.max()))

    def contains(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> np.ndarray:
        """True where (x, y) lies inside the vertex grid (edges included)."""
        x_min, x_max, y_min, y_max = self.bounds_m
        x = np.asarray(x_m, dtype=np.float64)
        y = np.asarray(y_m, dtype=np.float64)
        return (x >= x_min) & (x <= x_max) & (y >= y_min) & (y <= y_max)

    def world_to_index(
        self, x_m: np.ndarray | float, y_m: np.ndarray | float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Fractional vertex indices (fx, fy) of world points, not clamped."""
        x = np.asarray(x_m, dtype=np.float64)
        y = np.asarray(y_m, dtype=np.float64)
        return ((x - self.origin_xy_m[0]) / self.cell_size_m, (y - self.origin_xy_m[1]) / self.cell_size_m)

    def vertex_xy(self, ix: np.ndarray | int, iy: np.ndarray | int) -> tuple[np.ndarray, np.ndarray]:
        """World (x, y) of vertices [ix, iy]."""
        return (
            self.origin_xy_m[0] + np.asarray(ix, dtype=np.float64) * self.cell_size_m,
            self.origin_xy_m[1] + np.asarray(iy, dtype=np.float64) * self.cell_size_m,
        )

    # --- queries --------------------------------------------------------------------------------

    def height_at(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> np.ndarray:
        """Bilinear terrain height (m) at world points; broadcasts x and y; clamps to the edge outside."""
        fx, fy = self.world_to_index(x_m, y_m)
        fx, fy = np.broadcast_arrays(fx, fy)
        return bilinear(self.heights_m, fx, fy)

    def label_at(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> np.ndarray:
        """Class id (uint8) of the nearest vertex; clamps to the edge outside."""
        fx, fy = self.world_to_index(x_m, y_m)
        fx, fy = np.broadcast_arrays(fx, fy)
        nx, ny = self.shape
        ix = np.clip(np.rint(fx), 0, nx - 1).astype(np.intp)
        iy = np.clip(np.rint(fy), 0, ny - 1).astype(np.intp)
        return self.labels[ix, iy]


def bilinear(heights: np.ndarray, fx: np.ndarray, fy: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of a vertex grid at fractional indices, clamped to the grid."""
    nx, ny = heights.shape
    fx = np.clip(fx, 0.0, nx - 1.0)
    fy = np.clip(fy, 0.0, ny - 1.0)
    # The lower corner stops one short of the last vertex so the upper corner exists;
    # at the last vertex the weight of the upper corner is then exactly 1.
    ix = np.minimum(fx.astype(np.intp), nx - 2)
    iy = np.minimum(fy.astype(np.intp), ny - 2)
    tx = fx - ix
    ty = fy - iy
    h00 = heights[ix, iy]
    h10 = heights[ix + 1, iy]
    h01 = heights[ix, iy + 1]
    h11 = heights[ix + 1, iy + 1]
    low = h00 + (h01 - h00) * ty
    high = h10 + (h11 - h10) * ty
    return low + (high - low) * tx


def flat_field(size_m: float = 20.0, cell_size_m: float = 0.05, height_m: float = 0.0) -> HeightField:
    """A level square field of side size_m centred on the world origin, labelled flat."""
    if size_m <= cell_size_m:
        raise ValueError(f"size_m ({size_m}) must exceed cell_size_m ({cell_size_m})")
    n = int(round(size_m / cell_size_m)) + 1
    half = 0.5 * (n - 1) * cell_size_m
    heights = np.full((n, n), height_m, dtype=np.float32)
    labels = np.full((n, n), TERRAIN_CLASSES.index("flat"), dtype=np.uint8)
    return HeightField(heights, cell_size_m, (-half, -half), labels)
