"""Score both terrain classifiers on held-out generated height maps (`make eval-classifier`).

    python -m solo12_terrain_classifier.evaluate [--maps-per-class 5000] [--seed 9000] [--weights PATH]

Draws maps_per_class clean maps of every class from the generator with seeds
the training script never uses (dataset.py says how poses and ground truth
are chosen), and the same maps with the Table III height noise (uniform
+-0.1 m per height). Prints, per classifier and condition, the per-class
recall and precision and the confusion matrix (rows: truth, columns:
prediction), recall per difficulty row of the training matrix (row = floor(10 d);
the held-out maps span rows 1-9) for every class and, within rough and stairs,
every terrain type, the time to classify one map and 1024 maps, the issue's bars,
and ends with

    rule_min_recall=... learned_min_recall=... (clean maps) and the noisy figures.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from solo12_terrain_classifier.classes import (
    BRIDGE,
    CLASS_OF_TYPE,
    TERRAIN_CLASSES,
    TERRAIN_TYPES,
    TRENCH,
)
from solo12_terrain_classifier.classifier import TerrainClassifier, make_classifier
from solo12_terrain_classifier.dataset import TABLE_III_HEIGHT_NOISE_M, add_height_noise, draw_dataset

DEFAULT_SEED = 9000  # training/train_classifier.py draws from 1000 + seed and 2000 + seed
BAR = 0.95
TIMING_BATCH = 1024
N_ROWS = 10  # difficulty rows of the training matrix
SPLIT_BY_TYPE = ("rough", "stairs")  # classes made of several terrain types


def confusion_matrix(truth: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    n = len(TERRAIN_CLASSES)
    matrix = np.zeros((n, n), dtype=np.int64)
    np.add.at(matrix, (truth, predicted), 1)
    return matrix


def recall_precision(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-class recall (row-normalised diagonal) and precision (column-normalised; 1 if never predicted)."""
    diagonal = np.diag(matrix).astype(np.float64)
    recall = diagonal / np.maximum(matrix.sum(axis=1), 1)
    predicted = matrix.sum(axis=0)
    precision = np.where(predicted > 0, diagonal / np.maximum(predicted, 1), 1.0)
    return recall, precision


def print_report(title: str, matrix: np.ndarray) -> None:
    recall, precision = recall_precision(matrix)
    accuracy = np.trace(matrix) / matrix.sum()
    print(f"\n== {title}: accuracy {accuracy:.4f}, min recall {recall.min():.4f}")
    print(f"{'class':>8} {'recall':>7} {'precision':>9}")
    for name, r, p in zip(TERRAIN_CLASSES, recall, precision, strict=True):
        print(f"{name:>8} {r:7.4f} {p:9.4f}")
    print("confusion (rows truth, columns predicted):")
    print(" " * 9 + "".join(f"{name:>8}" for name in TERRAIN_CLASSES))
    for name, row in zip(TERRAIN_CLASSES, matrix, strict=True):
        print(f"{name:>8} " + "".join(f"{v:8d}" for v in row))


def difficulty_rows(difficulties: np.ndarray) -> np.ndarray:
    """Row of the 10-row training matrix a difficulty belongs to (row i has d = i / 10)."""
    return np.minimum((np.asarray(difficulties) * N_ROWS + 1e-9).astype(np.int64), N_ROWS - 1)


def print_recall_by_row(
    title: str, truth: np.ndarray, predicted: np.ndarray, type_ids: np.ndarray, rows: np.ndarray
) -> None:
    """Recall per class and difficulty row; rough and stairs also split by terrain type."""
    present = np.unique(rows)
    print(f"\n-- {title}: recall by difficulty row (n per cell ~ maps_per_class / rows / types)")
    print(f"{'class (type)':>30} " + "".join(f"{f'row {r}':>7}" for r in present) + f"{'all':>7}")
    for cls, name in enumerate(TERRAIN_CLASSES):
        groups = [(name, truth == cls)]
        if name in SPLIT_BY_TYPE:
            groups += [
                (f"  {name} ({t})", (truth == cls) & (type_ids == TERRAIN_TYPES.index(t)))
                for t in TERRAIN_TYPES
                if CLASS_OF_TYPE[t] == name
            ]
        for label, mask in groups:
            hits = predicted[mask] == cls
            cells = [hits[rows[mask] == r].mean() if np.any(rows[mask] == r) else np.nan for r in present]
            print(f"{label:>30} " + "".join(f"{v:7.3f}" for v in cells) + f"{hits.mean():7.3f}")


def time_classify_us(
    classifier: TerrainClassifier, maps: np.ndarray, batch_size: int, repeats: int
) -> tuple[float, float]:
    """Median and best wall time (us) to classify one batch of batch_size maps."""
    batch = maps[np.random.default_rng(0).choice(len(maps), batch_size, replace=False)]
    classifier.classify(batch)
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        classifier.classify(batch)
        times.append((time.perf_counter() - started) * 1e6)
    return float(np.median(times)), float(np.min(times))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--maps-per-class", type=int, default=5000)
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED, help="held-out dataset seed")
    parser.add_argument("--weights", type=Path, default=None, help="learned weights (default: shipped)")
    args = parser.parse_args(argv)
    if args.maps_per_class < 1:
        parser.error("--maps-per-class must be >= 1")

    started = time.perf_counter()
    held_out = draw_dataset(args.maps_per_class, args.seed)
    noisy = add_height_noise(held_out.maps_m, TABLE_III_HEIGHT_NOISE_M, np.random.default_rng(args.seed + 1))
    print(
        f"drew {len(held_out.labels)} held-out maps ({args.maps_per_class} per class, seed {args.seed}) "
        f"in {time.perf_counter() - started:.1f} s; noisy copy: uniform +-{TABLE_III_HEIGHT_NOISE_M} m"
    )
    classifiers = {"rule": make_classifier("rule"), "learned": make_classifier("learned", args.weights)}
    rows = difficulty_rows(held_out.difficulties)
    results: dict[str, float] = {}
    for name, classifier in classifiers.items():
        for condition, maps in (("clean", held_out.maps_m), ("noisy", noisy)):
            predicted = classifier.classify(maps)
            matrix = confusion_matrix(held_out.labels, predicted)
            print_report(f"{name} classifier, {condition} maps", matrix)
            print_recall_by_row(
                f"{name} classifier, {condition} maps", held_out.labels, predicted, held_out.type_ids, rows
            )
            recall, precision = recall_precision(matrix)
            results[f"{name}_{condition}_min_recall"] = float(recall.min())
            results[f"{name}_{condition}_accuracy"] = float(np.trace(matrix) / matrix.sum())
            for cls in (TRENCH, BRIDGE):
                results[f"{name}_{condition}_{TERRAIN_CLASSES[cls]}_recall"] = float(recall[cls])
                results[f"{name}_{condition}_{TERRAIN_CLASSES[cls]}_precision"] = float(precision[cls])
        median_us, best_us = time_classify_us(classifier, held_out.maps_m, TIMING_BATCH, repeats=20)
        single_us, single_best_us = time_classify_us(classifier, held_out.maps_m, 1, repeats=200)
        results[f"{name}_us_per_{TIMING_BATCH}"] = median_us
        results[f"{name}_us_per_map"] = single_us
        print(
            f"\n{name}: classify {TIMING_BATCH} maps: median {median_us:.0f} us, best {best_us:.0f} us; "
            f"one map: median {single_us:.0f} us, best {single_best_us:.0f} us (shared machine: wall time)"
        )

    rule_trench_bridge = min(
        results[f"rule_clean_{c}_{m}"] for c in ("trench", "bridge") for m in ("recall", "precision")
    )
    print("\nbars:")
    print(
        f"  rule, clean: trench and bridge recall and precision >= {BAR}: "
        f"{'PASS' if rule_trench_bridge >= BAR else 'FAIL'} (lowest {rule_trench_bridge:.4f})"
    )
    learned_clean = results["learned_clean_min_recall"]
    print(
        f"  learned, clean: recall >= {BAR} on every class: "
        f"{'PASS' if learned_clean >= BAR else 'FAIL'} (lowest {learned_clean:.4f})"
    )
    beats = (
        results["learned_noisy_accuracy"] > results["rule_noisy_accuracy"]
        and results["learned_noisy_min_recall"] > results["rule_noisy_min_recall"]
    )
    print(
        f"  learned beats rule on noisy maps (accuracy and min recall): {'PASS' if beats else 'FAIL'} "
        f"(accuracy {results['learned_noisy_accuracy']:.4f} vs {results['rule_noisy_accuracy']:.4f}, "
        f"min recall {results['learned_noisy_min_recall']:.4f} vs {results['rule_noisy_min_recall']:.4f})"
    )
    learned_noisy = results["learned_noisy_min_recall"]
    print(
        f"  learned, noisy: recall >= {BAR} on every class: "
        f"{'PASS' if learned_noisy >= BAR else 'FAIL'} (lowest {learned_noisy:.4f}; the per-row tables "
        "above show where: low rows of rough slope and stairs carry features below the noise)"
    )
    print(f"wall_s {time.perf_counter() - started:.0f}")
    print(
        f"rule_min_recall={results['rule_clean_min_recall']:.4f} "
        f"learned_min_recall={results['learned_clean_min_recall']:.4f} "
        f"rule_noisy_min_recall={results['rule_noisy_min_recall']:.4f} "
        f"learned_noisy_min_recall={results['learned_noisy_min_recall']:.4f} "
        f"rule_noisy_accuracy={results['rule_noisy_accuracy']:.4f} "
        f"learned_noisy_accuracy={results['learned_noisy_accuracy']:.4f} "
        f"rule_us_per_1024={results['rule_us_per_1024']:.0f} "
        f"learned_us_per_1024={results['learned_us_per_1024']:.0f} "
        f"learned_us_per_map={results['learned_us_per_map']:.0f}"
    )


if __name__ == "__main__":
    main()
