"""Adaptive reward manager: per-terrain-class scale tables, the penalty curriculum, per-term logs.

The scale table of each env is picked every step by the class the shared terrain classifier gives
its height map (with the paper's 5 % classification noise, applied by the env). Tables are
checked when built: every scale names a term, every term has a scale, signs match the names.
The terms run on the state's arrays (numpy, or torch on the physics device); the scale tables
stay numpy and go to the device once per learning iteration (the penalty factor changes them).
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from solo12_description.arrays import is_numpy, namespace
from solo12_terrain_classifier.classes import TERRAIN_CLASSES

from training.reward_terms import REWARD_TERMS, RewardState

DEFAULT_REWARDS_YAML = Path(__file__).resolve().parent / "config" / "rewards.yaml"


@dataclass(frozen=True)
class PenaltyCurriculum:
    """Factor on every negative term: 0 before start_iteration, then ((it - start) / ramp) ** power."""

    start_iteration: int = 500
    ramp_iterations: int = 4500
    power: float = 1.5

    def factor(self, iteration: int) -> float:
        if iteration < self.start_iteration:
            return 0.0
        if self.ramp_iterations <= 0:
            return 1.0
        return float(min(1.0, ((iteration - self.start_iteration) / self.ramp_iterations) ** self.power))


def _check_table(name: str, table: dict, require_all: bool) -> None:
    unknown = sorted(set(table) - set(REWARD_TERMS))
    if unknown:
        raise KeyError(
            f"reward table {name!r}: no reward term named {unknown}; terms are {sorted(REWARD_TERMS)}"
        )
    if require_all:
        missing = sorted(set(REWARD_TERMS) - set(table))
        if missing:
            raise KeyError(f"reward table {name!r}: no scale for terms {missing}")
    for term, scale in table.items():
        if not isinstance(scale, int | float) or not np.isfinite(scale):
            raise ValueError(f"reward table {name!r}: scale of {term} is {scale!r}, not a finite number")
        if term.startswith("reward_") and scale < 0 or term.startswith("cost_") and scale > 0:
            raise ValueError(
                f"reward table {name!r}: {term} = {scale}: reward_* scales must be >= 0, cost_* <= 0"
            )


def load_scale_tables(
    path: Path = DEFAULT_REWARDS_YAML,
    overrides: dict[str, float] | None = None,
    class_overrides: dict[str, dict[str, float]] | None = None,
) -> dict[str, dict[str, float]]:
    """{class name: {term: scale}} for every terrain class; `overrides` change the default table,
    `class_overrides` ({class: {term: scale}}) the named classes' tables after the file's own."""
    raw = yaml.safe_load(Path(path).read_text())
    if set(raw) - {"default", "classes"}:
        raise KeyError(f"{path}: unknown top-level keys {sorted(set(raw) - {'default', 'classes'})}")
    default = dict(raw["default"])
    _check_table("default", default, require_all=True)
    if overrides:
        _check_table("overrides", overrides, require_all=False)
        default.update(overrides)
    class_tables = {cls: dict(diff or {}) for cls, diff in (raw.get("classes") or {}).items()}
    for cls, diff in (class_overrides or {}).items():
        class_tables.setdefault(cls, {}).update(diff)
    unknown_classes = sorted(set(class_tables) - set(TERRAIN_CLASSES))
    if unknown_classes:
        raise KeyError(f"{path}: unknown terrain classes {unknown_classes}; classes are {TERRAIN_CLASSES}")
    tables = {}
    for cls in TERRAIN_CLASSES:
        table = dict(default)
        diff = class_tables.get(cls) or {}
        _check_table(cls, diff, require_all=False)
        table.update(diff)
        tables[cls] = table
    return tables


class RewardManager:
    """Weighted sum of the named terms with a scale row per env (its terrain class)."""

    def __init__(
        self,
        tables: dict[str, dict[str, float]],
        dt_s: float,
        curriculum: PenaltyCurriculum,
        adaptive: bool = True,
    ) -> None:
        for cls in TERRAIN_CLASSES:
            if cls not in tables:
                raise KeyError(f"no reward table for terrain class {cls!r}")
            _check_table(cls, tables[cls], require_all=True)
        # Terms whose scale is zero in every table are never evaluated.
        self.term_names = [t for t in REWARD_TERMS if any(tables[c][t] != 0.0 for c in TERRAIN_CLASSES)]
        # Without adaptive rewards every class uses the default (flat) table.
        rows = [tables[c if adaptive else "flat"] for c in TERRAIN_CLASSES]
        self.scales = np.array([[row[t] for t in self.term_names] for row in rows], dtype=np.float64)
        self.negative = self.scales < 0.0
        self.dt_s = dt_s
        self.curriculum = curriculum
        self.iteration = 0
        self._device_table: tuple | None = None  # ((iteration, device, dtype), table there)

    def scales_for(self, class_ids: np.ndarray, dtype=None) -> np.ndarray:
        """(N, n_terms) scales with the penalty curriculum factor applied to negative ones; class_ids
        numpy (a numpy table) or a tensor (the table in `dtype` on its device, once per iteration)."""
        factor = self.curriculum.factor(self.iteration)
        table = np.where(self.negative, self.scales * factor, self.scales)
        xp = namespace(class_ids)
        if is_numpy(xp):
            return table[class_ids]
        key = (self.iteration, class_ids.device, dtype)
        if self._device_table is None or self._device_table[0] != key:
            self._device_table = (key, xp.asarray(table, dtype=dtype, device=class_ids.device))
        return self._device_table[1][class_ids]

    def compute(self, state: RewardState, class_ids: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Total reward (N,) and each term's weighted contribution (N,) by name."""
        xp = state.xp
        values = xp.stack([REWARD_TERMS[t](state) for t in self.term_names], axis=1)
        weighted = self.scales_for(class_ids, values.dtype) * values * self.dt_s
        # A non-finite term (never expected) must not poison PPO: count it as zero.
        weighted = xp.nan_to_num(weighted, nan=0.0, posinf=0.0, neginf=0.0)
        per_term = {t: weighted[:, i] for i, t in enumerate(self.term_names)}
        return xp.sum(weighted, axis=1), per_term
