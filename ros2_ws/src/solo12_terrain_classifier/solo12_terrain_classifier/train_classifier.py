"""Train the learned terrain classifier and write its weights (a no-pickle .npz).

    python -m solo12_terrain_classifier.train_classifier [--maps-per-class N] [--epochs E]
        [--seed S] [--out PATH]

Data: class-balanced height maps drawn from the generator (dataset.py), seeded;
ground truth is the generator's label under the base. Every batch is augmented
on the fly: mirrored in x and/or y (no class depends on direction: stairs up
reversed are stairs down, a corridor is one either way) and, for half the
maps, uniform height noise of up to the Table III amplitude (0.1 m), so one
network serves clean synthetic maps and noisy perceived ones. Runs on one CPU
thread (the machine is shared) in a few minutes; prints progress per epoch and
ends with a `key=value` line.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
from solo12_description.constants import HEIGHT_MAP_SHAPE, HEIGHT_MAP_SIZE

from solo12_terrain_classifier.classes import TERRAIN_CLASSES
from solo12_terrain_classifier.dataset import TABLE_III_HEIGHT_NOISE_M, add_height_noise, draw_dataset
from solo12_terrain_classifier.learned_classifier import (
    DEFAULT_WEIGHTS_PATH,
    FEATURE_CLIP_M,
    FEATURE_SCALE_M,
    FEATURE_SIZE,
    LearnedClassifier,
    map_features,
)

# Dataset seeds: training and validation here; evaluate.py draws its held-out maps from others.
TRAIN_SEED = 1000
VALIDATION_SEED = 2000
HIDDEN_SIZES = (64, 32)
NOISY_FRACTION = 0.5  # share of each batch that gets height noise


def build_network(hidden_sizes: tuple[int, ...] = HIDDEN_SIZES) -> torch.nn.Sequential:
    layers: list[torch.nn.Module] = []
    width = FEATURE_SIZE
    for hidden in hidden_sizes:
        layers += [torch.nn.Linear(width, hidden), torch.nn.ReLU()]
        width = hidden
    layers.append(torch.nn.Linear(width, len(TERRAIN_CLASSES)))
    return torch.nn.Sequential(*layers)


def augment(maps_m: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Random x/y mirror of each map, then Table III noise (random amplitude) on NOISY_FRACTION of them."""
    grid = maps_m.reshape(-1, *HEIGHT_MAP_SHAPE).copy()
    flip_x = rng.random(len(grid)) < 0.5
    flip_y = rng.random(len(grid)) < 0.5
    grid[flip_x] = grid[flip_x, ::-1, :]
    grid[flip_y] = grid[flip_y, :, ::-1]
    out = grid.reshape(-1, HEIGHT_MAP_SIZE)
    noisy = rng.random(len(out)) < NOISY_FRACTION
    amplitude = rng.uniform(0.0, TABLE_III_HEIGHT_NOISE_M, size=(int(noisy.sum()), 1)).astype(np.float32)
    out[noisy] += amplitude * rng.uniform(-1.0, 1.0, size=(int(noisy.sum()), HEIGHT_MAP_SIZE)).astype(
        np.float32
    )
    return out


def to_classifier(network: torch.nn.Sequential) -> LearnedClassifier:
    linears = [m for m in network if isinstance(m, torch.nn.Linear)]
    weights = [m.weight.detach().numpy().T.copy() for m in linears]  # numpy layers compute x @ W
    biases = [m.bias.detach().numpy().copy() for m in linears]
    return LearnedClassifier(weights, biases, FEATURE_CLIP_M, FEATURE_SCALE_M)


def min_recall(predicted: np.ndarray, truth: np.ndarray) -> float:
    return min(float(np.mean(predicted[truth == c] == c)) for c in range(len(TERRAIN_CLASSES)))


def train(maps_per_class: int, epochs: int, seed: int, out: Path, batch_size: int = 64) -> LearnedClassifier:
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    started = time.perf_counter()
    training = draw_dataset(maps_per_class, TRAIN_SEED + seed)
    maps, labels = training.maps_m, training.labels
    validation = draw_dataset(max(200, maps_per_class // 10), VALIDATION_SEED + seed)
    val_maps, val_labels = validation.maps_m, validation.labels
    val_noisy = add_height_noise(val_maps, TABLE_III_HEIGHT_NOISE_M, np.random.default_rng(VALIDATION_SEED))
    elapsed_s = time.perf_counter() - started
    print(f"drew {len(maps)} training and {len(val_maps)} validation maps in {elapsed_s:.1f} s", flush=True)

    network = build_network()
    optimizer = torch.optim.Adam(network.parameters(), lr=2e-3, weight_decay=1e-5)
    steps_per_epoch = int(np.ceil(len(maps) / batch_size))
    scheduler = torch.optim.lr_scheduler.OneCycleLR(
        optimizer, max_lr=2e-3, total_steps=epochs * steps_per_epoch, pct_start=0.15
    )
    labels_t = torch.from_numpy(labels)
    for epoch in range(epochs):
        network.train()
        order = rng.permutation(len(maps))
        loss_sum, correct = 0.0, 0
        for start in range(0, len(maps), batch_size):
            idx = order[start : start + batch_size]
            x = torch.from_numpy(map_features(augment(maps[idx], rng)))
            y = labels_t[idx]
            logits = network(x)
            loss = torch.nn.functional.cross_entropy(logits, y)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            scheduler.step()
            loss_sum += loss.item() * len(idx)
            correct += int((logits.argmax(dim=1) == y).sum())
        classifier = to_classifier(network)
        clean_pred, noisy_pred = classifier.classify(val_maps), classifier.classify(val_noisy)
        clean_acc, noisy_acc = np.mean(clean_pred == val_labels), np.mean(noisy_pred == val_labels)
        print(
            f"epoch {epoch + 1:2d}/{epochs}  loss {loss_sum / len(maps):.4f}  "
            f"train_acc {correct / len(maps):.4f}  "
            f"val_clean_acc {clean_acc:.4f} (min recall {min_recall(clean_pred, val_labels):.3f})  "
            f"val_noisy_acc {noisy_acc:.4f} (min recall {min_recall(noisy_pred, val_labels):.3f})  "
            f"{time.perf_counter() - started:.0f} s",
            flush=True,
        )
    classifier = to_classifier(network)
    classifier.save(
        out,
        seed=str(seed),
        maps_per_class=str(maps_per_class),
        epochs=str(epochs),
        hidden_sizes=",".join(str(h) for h in HIDDEN_SIZES),
    )
    clean_pred = classifier.classify(val_maps)
    noisy_pred = classifier.classify(val_noisy)
    print(
        f"weights={out} size_kb={out.stat().st_size / 1024:.0f} "
        f"val_clean_min_recall={min_recall(clean_pred, val_labels):.4f} "
        f"val_noisy_min_recall={min_recall(noisy_pred, val_labels):.4f} "
        f"wall_s={time.perf_counter() - started:.0f}"
    )
    return classifier


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--maps-per-class", type=int, default=10000, help="training maps per class")
    parser.add_argument("--epochs", type=int, default=24)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=DEFAULT_WEIGHTS_PATH, help="weights file to write")
    args = parser.parse_args(argv)
    if args.maps_per_class < 1 or args.epochs < 1:
        parser.error("--maps-per-class and --epochs must be >= 1")
    train(args.maps_per_class, args.epochs, args.seed, args.out)


if __name__ == "__main__":
    main()
