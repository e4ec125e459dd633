"""What the terrain curriculum teaches, per terrain type: progress, corridors entered, labels.

Shared by the training env (TensorBoard logs under Terrain/<type>/..., `episode_values`) and
`make eval-terrain` (`TypeTally`),
so a short training run and an evaluation report the same figures:

- moved_up / moved_down / fell: the curriculum's verdict on each finished episode and the
  training terminations (base contact, |roll| > 2 rad);
- entered / passed (trench and bridge tiles): the base got ENTERED_DEPTH_M past the corridor
  mouth (r = 1.28 m from the tile centre, so the whole body is inside), or out of the far end
  (r > 3.68 m);
- label_rate: of the steps the base stands on ground of the tile's own class (the generator's
  labels: a trench corridor, not the hub; a stair flight, not the platform), the share the
  classifier (before the training's classification noise) gives that class: how often the
  adaptive reward tables really apply where they should;
- stumble_rate: the share of steps on which some foot pushes into a vertical face (its net
  contact force mostly horizontal, training.backend.stumbling), whether or not a task pays for it.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
from solo12_terrain_classifier.terrain import RADIAL_INNER_M, RADIAL_OUTER_M

ENTERED_DEPTH_M = 0.3  # base this far past the mouth: the body (0.4 m long) is in the corridor
COUNT_KEYS = ("episodes", "falls", "moved_up", "moved_down", "entered", "passed")
NARROW_TYPES = ("trench", "bridge")


class EpisodeTracker:
    """Per env, over its current episode: deepest radius from the tile centre, label hit counts,
    stumbling steps."""

    COUNTERS = ("own_ground_steps", "label_hits", "steps", "stumble_steps")  # step counts per env

    def __init__(self, num_envs: int) -> None:
        self.max_radius_m = np.zeros(num_envs)
        for name in self.COUNTERS:
            setattr(self, name, np.zeros(num_envs, dtype=np.int64))

    def observe(
        self,
        radius_m: np.ndarray,
        on_own_ground: np.ndarray,
        own_label: np.ndarray | None,
        stumbling: np.ndarray,
    ) -> None:
        """One step of every env: base radius from its tile centre, whether the ground under the
        base has the tile's class, whether the classifier gave that class (None: not classified),
        whether some foot stumbled."""
        np.maximum(self.max_radius_m, radius_m, out=self.max_radius_m)
        self.steps += 1
        self.stumble_steps += stumbling
        if own_label is None:
            return
        self.own_ground_steps += on_own_ground
        self.label_hits += own_label & on_own_ground

    def finish(self, env_ids: np.ndarray) -> dict[str, np.ndarray]:
        """The figures of the episodes of env_ids so far (at their end: the finished episodes')."""
        out = {
            "entered": self.max_radius_m[env_ids] > RADIAL_INNER_M + ENTERED_DEPTH_M,
            "passed": self.max_radius_m[env_ids] > RADIAL_OUTER_M,
        }
        out.update({name: getattr(self, name)[env_ids] for name in self.COUNTERS})  # copies
        return out

    def reset(self, env_ids: np.ndarray) -> None:
        """New episodes for env_ids."""
        self.max_radius_m[env_ids] = 0
        for name in self.COUNTERS:
            getattr(self, name)[env_ids] = 0


class TypeTally:
    """Sums of finished episodes per terrain type; rates and counts for reports and logs."""

    def __init__(self) -> None:
        self.sums: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))

    def add(
        self,
        types: np.ndarray,
        episode: dict[str, np.ndarray],
        moved_up: np.ndarray,
        moved_down: np.ndarray,
        fell: np.ndarray,
    ) -> None:
        """Finished episodes: their tile types, EpisodeTracker.finish() figures and verdicts."""
        for kind in dict.fromkeys(types):
            mine = types == kind
            s = self.sums[str(kind)]
            s["episodes"] += int(mine.sum())
            s["falls"] += int(fell[mine].sum())
            s["moved_up"] += int(moved_up[mine].sum())
            s["moved_down"] += int(moved_down[mine].sum())
            for key in ("entered", "passed") + EpisodeTracker.COUNTERS:
                s[key] += int(episode[key][mine].sum())

    def rows(self) -> dict[str, dict[str, float]]:
        """Per type: the COUNT_KEYS counts (entered/passed for trench and bridge only), label and
        stumble rates."""
        out = {}
        for kind, s in sorted(self.sums.items()):
            row: dict[str, float] = {k: s[k] for k in COUNT_KEYS if k not in ("entered", "passed")}
            if kind in NARROW_TYPES:
                row["entered"] = s["entered"]
                row["passed"] = s["passed"]
            row["label_rate"] = _rate(s["label_hits"], s["own_ground_steps"])
            row["stumble_rate"] = _rate(s["stumble_steps"], s["steps"])
            out[kind] = row
        return out


def episode_values(
    types: np.ndarray,
    episode: dict[str, np.ndarray],
    moved_up: np.ndarray,
    moved_down: np.ndarray,
    fell: np.ndarray,
) -> dict[str, np.ndarray]:
    """Log values of finished episodes, `Terrain/<type>/<key>` -> one value per episode (0/1 flags,
    label rates), so that their mean over an iteration's episodes is the share (rsl_rl's logger
    concatenates the values of every step of an iteration before it averages)."""
    out = {}
    for kind in dict.fromkeys(types):
        mine = types == kind
        prefix = f"Terrain/{kind}/"
        out[prefix + "moved_up"] = moved_up[mine].astype(np.float32)
        out[prefix + "moved_down"] = moved_down[mine].astype(np.float32)
        out[prefix + "fell"] = fell[mine].astype(np.float32)
        if kind in NARROW_TYPES:
            out[prefix + "entered"] = episode["entered"][mine].astype(np.float32)
            out[prefix + "passed"] = episode["passed"][mine].astype(np.float32)
        lived = episode["steps"][mine]
        out[prefix + "stumble_rate"] = (episode["stumble_steps"][mine] / np.maximum(lived, 1)).astype(
            np.float32
        )
        steps = episode["own_ground_steps"][mine]
        if np.any(steps > 0):
            hits = episode["label_hits"][mine]
            out[prefix + "label_rate"] = (hits[steps > 0] / steps[steps > 0]).astype(np.float32)
    return out


def _rate(hits: int, steps: int) -> float:
    return hits / steps if steps else float("nan")
