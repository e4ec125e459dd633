"""One interface for the terrain classifiers: height maps in, class ids out.

The training env calls `classify` for every env every step and the
classifier_node calls it for one map, so both classifiers are vectorised over N
and neither needs torch at run time. Ids index `classes.TERRAIN_CLASSES`.

    clf = make_classifier("rule")        # the paper's stripe rule (+ slope/stairs/rough)
    clf = make_classifier("learned")     # small CNN run in numpy, weights shipped under weights/
    ids = clf.classify(height_maps_m)    # (N, 693) absolute heights -> (N,) int64
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from solo12_terrain_classifier.classes import TERRAIN_CLASSES

CLASSIFIER_KINDS = ("rule", "learned")


@runtime_checkable
class TerrainClassifier(Protocol):
    """What the training env and the classifier node rely on."""

    kind: str

    def classify(self, height_maps_m: np.ndarray) -> np.ndarray:
        """(N, 693) absolute terrain heights (m), index ix * 21 + iy -> (N,) int64 class ids."""
        ...


def class_names(class_ids: np.ndarray) -> list[str]:
    """Class names of an array of ids."""
    return [TERRAIN_CLASSES[int(i)] for i in np.asarray(class_ids).ravel()]


def make_classifier(kind: str, weights_path: str | Path | None = None) -> TerrainClassifier:
    """The classifier of that kind; `weights_path` overrides the shipped weights (learned only).

    Raises ValueError for an unknown kind, FileNotFoundError for a missing
    weights file and ValueError for a corrupt or mismatched one.
    """
    if kind == "rule":
        if weights_path is not None:
            raise ValueError("the rule classifier takes no weights file")
        from solo12_terrain_classifier.rule_classifier import RuleClassifier

        return RuleClassifier()
    if kind == "learned":
        from solo12_terrain_classifier.learned_classifier import DEFAULT_WEIGHTS_PATH, LearnedClassifier

        return LearnedClassifier.from_file(weights_path if weights_path is not None else DEFAULT_WEIGHTS_PATH)
    raise ValueError(f"unknown terrain classifier kind {kind!r}; expected one of {CLASSIFIER_KINDS}")
