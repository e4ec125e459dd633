"""Height-map sampler: the policy's yaw-aligned 33 x 21 grid of terrain heights around the base.

Grid points are solo12_description.constants.HEIGHT_MAP_X_M (forward, 33) x
HEIGHT_MAP_Y_M (left, 21), flattened with y fastest (index = ix * 21 + iy),
rotated by the base yaw only (roll and pitch ignored, as in legged_gym) and
shifted to the base position. `sample_around` takes the base orientation as a
quaternion and takes its yaw from solo12_description.orientation, the one yaw
the height-map node, the training env and the evaluators share. Values are absolute terrain heights (m),
bilinear on the heightfield, clamped to its edge outside it (HeightField's rule).

The training env calls this for thousands of envs every step and the node for
one robot at 50 Hz, so all that does not depend on the pose is computed once
per field in HeightMapSampler: grid offsets in cells, and per cell the four
bilinear coefficients packed into 16 bytes, so a point costs one gather.

Given torch tensors (the training env on MuJoCo Warp) the sampler computes on
their device, from a device copy of the same tables made once per device, with
the same per-robot float64 and per-point float32 operations in the same order:
on the same inputs it gives the numpy heights to rounding of cos/sin (measured
equal, tests/test_terrain_device.py). Two bodies, because the numpy one is built
for the host (blocks of 128 robots to stay in cache, in-place ufuncs, a complex128
view for a one-take gather, edge clamping only for the rows near an edge) and the
tensor one for a device (one pass over all points, a (cells, 4) row gather, the
edge clamp on every point as an integer compare, so no step waits for the device
to ask which rows are near an edge). torch is never imported here.
"""

from __future__ import annotations

import numpy as np
from solo12_description.arrays import is_tensor, namespace
from solo12_description.constants import HEIGHT_MAP_X_M, HEIGHT_MAP_Y_M
from solo12_description.orientation import yaw_from_quaternion

from solo12_terrain_classifier.heightfield import HeightField

CHUNK_ROBOTS = 128  # robots per block: ~90k points, temporaries of a few 100 kB


def grid_offsets_m(x_m: np.ndarray = HEIGHT_MAP_X_M, y_m: np.ndarray = HEIGHT_MAP_Y_M) -> np.ndarray:
    """(len(x) * len(y), 2) base-frame (x forward, y left) offsets of the grid points, y fastest."""
    gx, gy = np.meshgrid(np.asarray(x_m, dtype=np.float64), np.asarray(y_m, dtype=np.float64), indexing="ij")
    return np.stack([gx.ravel(), gy.ravel()], axis=-1)


class HeightMapSampler:
    """Samples one field at a base-frame grid around N bases; holds the per-field precomputation."""

    def __init__(
        self, field: HeightField, x_m: np.ndarray = HEIGHT_MAP_X_M, y_m: np.ndarray = HEIGHT_MAP_Y_M
    ):
        self.field = field
        offsets_cells = grid_offsets_m(x_m, y_m) / field.cell_size_m
        self.num_points = offsets_cells.shape[0]
        self._offset_x = offsets_cells[:, 0].astype(np.float32)
        self._offset_y = offsets_cells[:, 1].astype(np.float32)
        # Farther than any rotated grid point (cells): added to base-relative indices it keeps
        # them positive, so truncation is floor; bases closer than this to an edge get clamped.
        self._reach_cells = float(np.ceil(np.linalg.norm(offsets_cells, axis=1).max())) + 2.0
        self._nx, self._ny = field.shape
        h = field.heights_m.astype(np.float32)
        # Per cell [ix, iy]: h(tx, ty) = c0 + tx * c1 + ty * (c2 + tx * c3) for tx, ty in [0, 1].
        coeffs = np.empty((self._nx - 1, self._ny - 1, 4), dtype=np.float32)
        coeffs[..., 0] = h[:-1, :-1]
        coeffs[..., 1] = h[1:, :-1] - h[:-1, :-1]
        coeffs[..., 2] = h[:-1, 1:] - h[:-1, :-1]
        coeffs[..., 3] = h[1:, 1:] - h[1:, :-1] - h[:-1, 1:] + h[:-1, :-1]
        # Viewed as one 16-byte element per cell: one take() fetches all four.
        self._coeffs = coeffs.reshape(-1, 4).view(np.complex128).ravel()
        self._device_tables: dict = {}  # device -> (coefficients (cells, 4), offsets x, y) tensors

    def sample_around(self, base_xy_m: np.ndarray, base_quat: np.ndarray, quat_order: str) -> np.ndarray:
        """(N, num_points) heights around bases (N, 2) with world <- base quaternions (N, 4) stored
        in quat_order ("wxyz": MuJoCo, "xyzw": ROS); the grid turns with the base yaw only."""
        if is_tensor(base_quat):
            base_quat = base_quat.double()  # the yaw in float64, as numpy computes it
        return self.sample(base_xy_m, yaw_from_quaternion(base_quat, quat_order))

    def sample(self, base_xy_m: np.ndarray, yaw_rad: np.ndarray) -> np.ndarray:
        """(N, num_points) float32 terrain heights (m) around bases (N, 2) with yaws (N,); torch
        tensors in: a float32 tensor on their device (no finite check: it would wait for the
        device; a non-finite base gives non-finite heights, its indices are clamped in range)."""
        if is_tensor(base_xy_m):
            return self._sample_tensor(base_xy_m, yaw_rad)
        base = np.asarray(base_xy_m, dtype=np.float64)
        yaw = np.asarray(yaw_rad, dtype=np.float64).reshape(-1)
        if base.ndim != 2 or base.shape[1] != 2 or yaw.shape != (base.shape[0],):
            raise ValueError(f"base_xy_m must be (N, 2) and yaw_rad (N,), got {base.shape} and {yaw.shape}")
        if not (np.all(np.isfinite(base)) and np.all(np.isfinite(yaw))):
            raise ValueError("base_xy_m or yaw_rad contains NaN or inf")
        cell = self.field.cell_size_m
        reach = self._reach_cells
        # Base in fractional vertex indices, split into an integer part and a small positive
        # remainder so that float32 keeps ~1e-6 cell precision on fields thousands of cells wide.
        gx = (base[:, 0] - self.field.origin_xy_m[0]) / cell
        gy = (base[:, 1] - self.field.origin_xy_m[1]) / cell
        gx_int, gy_int = np.floor(gx), np.floor(gy)
        per_robot = (
            (gx - gx_int + reach).astype(np.float32)[:, None],
            (gy - gy_int + reach).astype(np.float32)[:, None],
            np.cos(yaw).astype(np.float32)[:, None],
            np.sin(yaw).astype(np.float32)[:, None],
            (gx_int - reach).astype(np.intp)[:, None],
            (gy_int - reach).astype(np.intp)[:, None],
            (gx - reach < 0.0)
            | (gx + reach > self._nx - 2)
            | (gy - reach < 0.0)
            | (gy + reach > self._ny - 2),
        )
        heights = np.empty((base.shape[0], self.num_points), dtype=np.float32)
        # Blocks of robots keep the temporaries in cache and out of fresh (page-faulting) memory.
        for first in range(0, base.shape[0], CHUNK_ROBOTS):
            block = slice(first, first + CHUNK_ROBOTS)
            self._sample_block(*(value[block] for value in per_robot), out=heights[block])
        return heights

    def _sample_block(
        self,
        rest_x: np.ndarray,
        rest_y: np.ndarray,
        cos: np.ndarray,
        sin: np.ndarray,
        base_ix: np.ndarray,
        base_iy: np.ndarray,
        near_edge: np.ndarray,
        out: np.ndarray,
    ) -> None:
        # Point = base + R(yaw) @ offset, in vertex indices relative to (base_ix, base_iy).
        fx = cos * self._offset_x
        tmp = sin * self._offset_y
        fx -= tmp
        fx += rest_x
        fy = np.multiply(sin, self._offset_x)
        np.multiply(cos, self._offset_y, out=tmp)
        fy += tmp
        fy += rest_y
        ix = fx.astype(np.intp)
        iy = fy.astype(np.intp)
        np.subtract(fx, ix, out=fx, casting="unsafe")  # now the in-cell fraction tx
        np.subtract(fy, iy, out=fy, casting="unsafe")
        ix += base_ix
        iy += base_iy
        if near_edge.any():
            self._clamp_rows(near_edge, ix, fx, self._nx)
            self._clamp_rows(near_edge, iy, fy, self._ny)
        flat = ix
        flat *= self._ny - 1
        flat += iy
        c = self._coeffs.take(flat).view(np.float32).reshape(flat.shape + (4,))
        np.multiply(c[..., 3], fx, out=out)
        out += c[..., 2]
        out *= fy
        np.multiply(c[..., 1], fx, out=tmp)
        out += tmp
        out += c[..., 0]

    def _sample_tensor(self, base_xy_m, yaw_rad):
        """sample() on the device of the tensors: the numpy body's formula and order of operations."""
        base = base_xy_m.double()
        yaw = yaw_rad.double().reshape(-1)
        if base.ndim != 2 or base.shape[1] != 2 or tuple(yaw.shape) != (base.shape[0],):
            raise ValueError(f"base_xy_m must be (N, 2) and yaw_rad (N,), got {base.shape} and {yaw.shape}")
        coeffs, offset_x, offset_y = self._tables_on(base)
        reach, cell = self._reach_cells, self.field.cell_size_m
        gx = (base[:, 0] - self.field.origin_xy_m[0]) / cell
        gy = (base[:, 1] - self.field.origin_xy_m[1]) / cell
        gx_int, gy_int = gx.floor(), gy.floor()
        rest_x = (gx - gx_int + reach).float()[:, None]
        rest_y = (gy - gy_int + reach).float()[:, None]
        cos, sin = yaw.cos().float()[:, None], yaw.sin().float()[:, None]
        fx = cos * offset_x - sin * offset_y + rest_x
        fy = sin * offset_x + cos * offset_y + rest_y
        ix, iy = fx.long(), fy.long()  # truncation, as numpy's astype (fx, fy > 0 by the reach)
        tx, ty = fx - ix.float(), fy - iy.float()  # exact in float32, as numpy's
        ix = ix + (gx_int - reach).long()[:, None]
        iy = iy + (gy_int - reach).long()[:, None]
        ix, tx = self._clamp_tensor(ix, tx, self._nx)
        iy, ty = self._clamp_tensor(iy, ty, self._ny)
        c = coeffs[ix * (self._ny - 1) + iy]  # (N, points, 4)
        return (c[..., 3] * tx + c[..., 2]) * ty + c[..., 1] * tx + c[..., 0]

    @staticmethod
    def _clamp_tensor(index, frac, n: int):
        """HeightField's edge rule for integer index + fraction in [0, 1): below the grid the first
        vertex, from the last vertex on the last cell's far side; the same values as _clamp_rows,
        without its float64 pass, on every point (interior points are left as they are)."""
        low, high = index < 0, index >= n - 1
        index = index.clamp(0, n - 2)
        frac = frac.masked_fill(low, 0.0).masked_fill(high, 1.0)
        return index, frac

    def _tables_on(self, like):
        """The coefficient table and grid offsets as float32 tensors on like's device (made once)."""
        tables = self._device_tables.get(like.device)
        if tables is None:
            xp = namespace(like)
            coeffs = self._coeffs.view(np.float32).reshape(-1, 4)
            tables = tuple(
                xp.asarray(np.array(a), dtype=xp.float32, device=like.device)
                for a in (coeffs, self._offset_x, self._offset_y)
            )
            self._device_tables[like.device] = tables
        return tables

    @staticmethod
    def _clamp_rows(rows: np.ndarray, index: np.ndarray, frac: np.ndarray, n: int) -> None:
        """Clamp the points of the given robots to the grid, in place (edge rule of HeightField)."""
        g = np.clip(index[rows] + frac[rows].astype(np.float64), 0.0, n - 1.0)
        i = np.minimum(g.astype(np.intp), n - 2)
        index[rows] = i
        frac[rows] = g - i


_SAMPLERS: dict[int, HeightMapSampler] = {}


def sample_height_map(field: HeightField, base_xy_m: np.ndarray, yaw_rad: np.ndarray) -> np.ndarray:
    """(N, 693) absolute terrain heights (m) at the policy's grid around N bases.

    base_xy_m (N, 2) world x, y (m); yaw_rad (N,) base yaws (rad). Samplers of
    the last few fields are cached here; a caller that keeps one field for
    long (the training env) can hold a HeightMapSampler itself.
    """
    sampler = _SAMPLERS.get(id(field))
    if sampler is None or sampler.field is not field:
        if len(_SAMPLERS) >= 4:
            _SAMPLERS.pop(next(iter(_SAMPLERS)))
        sampler = HeightMapSampler(field)
        _SAMPLERS[id(field)] = sampler
    return sampler.sample(base_xy_m, yaw_rad)
