"""Train the learned terrain classifier (a small CNN) and write its weights (a no-pickle .npz).

    python -m training.train_classifier [--maps-per-class N] [--epochs E]
        [--seed S] [--out PATH]

Data: class-balanced height maps drawn from the generator (dataset.py), seeded;
ground truth is the generator's label under the base. Every batch is augmented
on the fly: mirrored in x and/or y (no class depends on direction: stairs up
reversed are stairs down, a corridor is one either way) and given fresh height
noise: CLEAN_FRACTION of the maps none, the rest uniform noise whose amplitude is
the Table III 0.1 m for most and a random fraction of it for the others, so one
network serves clean synthetic maps and noisy perceived ones.

After training, per-class logit offsets are fitted on the validation maps (their
own seed, clean and noisy): a coordinate search for the offsets that maximise the
lowest recall on noisy maps while the lowest recall on clean maps stays at or
above CLEAN_RECALL_FLOOR. Where noise leaves a map ambiguous (a low-difficulty
rough slope reads as a smooth one), this decides which class pays, so the minimum
recall is not left to the class frequencies of the ambiguous maps. The offsets go
into the last bias, so inference is unchanged.

Runs on one CPU thread (the machine is shared); prints progress per epoch and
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
    INPUT_CHANNELS_M,
    LearnedClassifier,
    conv_output_size,
    map_channels,
)

# Dataset seeds: training and validation here; evaluate.py draws its held-out maps from others.
TRAIN_SEED = 1000
VALIDATION_SEED = 2000
CONV_CHANNELS = (16, 32, 32)
CONV_STRIDES = (2, 2, 2)
HIDDEN_SIZES = (64,)
CLEAN_FRACTION = 0.3  # share of each batch without noise
FULL_NOISE_FRACTION = 0.75  # of the noisy ones: the full Table III amplitude (the rest: U(0, 1) of it)
CLEAN_RECALL_FLOOR = 0.965  # on validation maps; the bar is 0.95 on held-out ones
BATCH_SIZE = 128
LEARNING_RATE = 3e-3
N_CLASSES = len(TERRAIN_CLASSES)


def build_network() -> torch.nn.Sequential:
    layers: list[torch.nn.Module] = []
    (h, w), c_in = HEIGHT_MAP_SHAPE, len(INPUT_CHANNELS_M)
    for c_out, stride in zip(CONV_CHANNELS, CONV_STRIDES, strict=True):
        layers += [torch.nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1), torch.nn.ReLU()]
        h, w, c_in = conv_output_size(h, stride), conv_output_size(w, stride), c_out
    layers.append(torch.nn.Flatten())
    width = h * w * c_in
    for hidden in HIDDEN_SIZES:
        layers += [torch.nn.Linear(width, hidden), torch.nn.ReLU()]
        width = hidden
    layers.append(torch.nn.Linear(width, N_CLASSES))
    return torch.nn.Sequential(*layers)


def augment(maps_m: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Random x/y mirror of each map, then fresh height noise as the module docstring says."""
    grid = maps_m.reshape(-1, *HEIGHT_MAP_SHAPE).copy()
    flip_x = rng.random(len(grid)) < 0.5
    flip_y = rng.random(len(grid)) < 0.5
    grid[flip_x] = grid[flip_x, ::-1, :]
    grid[flip_y] = grid[flip_y, :, ::-1]
    out = grid.reshape(-1, HEIGHT_MAP_SIZE)
    partial_m = rng.uniform(0.0, TABLE_III_HEIGHT_NOISE_M, len(out))
    amplitude_m = np.where(rng.random(len(out)) < FULL_NOISE_FRACTION, TABLE_III_HEIGHT_NOISE_M, partial_m)
    amplitude_m[rng.random(len(out)) < CLEAN_FRACTION] = 0.0
    noise = rng.uniform(-1.0, 1.0, size=out.shape).astype(np.float32)
    out += amplitude_m[:, None].astype(np.float32) * noise
    return out


def to_torch_input(maps_m: np.ndarray) -> torch.Tensor:
    """(N, 693) heights -> (N, C, 33, 21): the numpy channels in torch's layout."""
    return torch.from_numpy(map_channels(maps_m, INPUT_CHANNELS_M)).permute(0, 3, 1, 2).contiguous()


def to_classifier(network: torch.nn.Sequential, logit_offsets: np.ndarray | None = None) -> LearnedClassifier:
    """The numpy classifier computing what `network` computes (plus optional per-class logit offsets)."""
    convs = [m for m in network if isinstance(m, torch.nn.Conv2d)]
    linears = [m for m in network if isinstance(m, torch.nn.Linear)]
    conv_w = [m.weight.detach().permute(2, 3, 1, 0).numpy().copy() for m in convs]  # -> (3, 3, in, out)
    conv_b = [m.bias.detach().numpy().copy() for m in convs]
    # torch flattens (C, H, W), numpy (H, W, C): reorder the first dense layer's inputs.
    (h, w), c = HEIGHT_MAP_SHAPE, convs[-1].out_channels
    for m in convs:
        h, w = conv_output_size(h, m.stride[0]), conv_output_size(w, m.stride[0])
    first = linears[0].weight.detach().numpy().reshape(-1, c, h, w)
    first = first.transpose(2, 3, 1, 0).reshape(h * w * c, -1)
    dense_w = [first.copy()] + [m.weight.detach().numpy().T.copy() for m in linears[1:]]
    dense_b = [m.bias.detach().numpy().copy() for m in linears]
    if logit_offsets is not None:
        dense_b[-1] = dense_b[-1] + logit_offsets.astype(np.float32)
    return LearnedClassifier(conv_w, conv_b, [m.stride[0] for m in convs], dense_w, dense_b, INPUT_CHANNELS_M)


def recalls(predicted: np.ndarray, truth: np.ndarray) -> np.ndarray:
    return np.array([np.mean(predicted[truth == c] == c) for c in range(N_CLASSES)])


def fit_logit_offsets(
    clean_logits: np.ndarray, noisy_logits: np.ndarray, truth: np.ndarray, rounds: int = 4
) -> np.ndarray:
    """Per-class logit offsets: lowest noisy recall up, lowest clean one >= CLEAN_RECALL_FLOOR."""

    def score(offsets: np.ndarray) -> tuple[float, float, float]:
        clean = recalls(np.argmax(clean_logits + offsets, axis=1), truth)
        noisy = recalls(np.argmax(noisy_logits + offsets, axis=1), truth)
        # Lexicographic: reach the clean floor first, then the noisy minimum, ties by the noisy mean.
        return min(float(clean.min()), CLEAN_RECALL_FLOOR), float(noisy.min()), float(noisy.mean())

    offsets = np.zeros(N_CLASSES)
    best = score(offsets)
    steps = np.linspace(-3.0, 3.0, 61)
    for _ in range(rounds):
        improved = False
        for c in range(N_CLASSES):
            for value in steps:
                trial = offsets.copy()
                trial[c] = value
                trial_score = score(trial)
                if trial_score > best:
                    best, offsets, improved = trial_score, trial, True
        if not improved:
            break
    return offsets


def train(maps_per_class: int, epochs: int, seed: int, out: Path) -> LearnedClassifier:
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    started = time.perf_counter()
    training = draw_dataset(maps_per_class, TRAIN_SEED + seed)
    maps, labels = training.maps_m, training.labels
    validation = draw_dataset(max(500, maps_per_class // 10), VALIDATION_SEED + seed)
    val_maps, val_labels = validation.maps_m, validation.labels
    val_noisy = add_height_noise(val_maps, TABLE_III_HEIGHT_NOISE_M, np.random.default_rng(VALIDATION_SEED))
    elapsed_s = time.perf_counter() - started
    print(f"drew {len(maps)} training and {len(val_maps)} validation maps in {elapsed_s:.1f} s", flush=True)

    network = build_network()
    n_params = sum(p.numel() for p in network.parameters())
    print(f"network: conv {CONV_CHANNELS} strides {CONV_STRIDES}, dense {HIDDEN_SIZES}; {n_params} weights")
    optimizer = torch.optim.AdamW(network.parameters(), lr=LEARNING_RATE, weight_decay=1e-4)
    steps_per_epoch = int(np.ceil(len(maps) / BATCH_SIZE))
    scheduler = torch.optim.lr_scheduler.OneCycleLR(
        optimizer, max_lr=LEARNING_RATE, total_steps=epochs * steps_per_epoch, pct_start=0.15
    )
    labels_t = torch.from_numpy(labels)
    for epoch in range(epochs):
        network.train()
        order = rng.permutation(len(maps))
        loss_sum, correct = 0.0, 0
        for start in range(0, len(maps), BATCH_SIZE):
            idx = order[start : start + BATCH_SIZE]
            logits = network(to_torch_input(augment(maps[idx], rng)))
            y = labels_t[idx]
            loss = torch.nn.functional.cross_entropy(logits, y)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            scheduler.step()
            loss_sum += loss.item() * len(idx)
            correct += int((logits.argmax(dim=1) == y).sum())
        classifier = to_classifier(network)
        clean_r = recalls(classifier.classify(val_maps), val_labels)
        noisy_r = recalls(classifier.classify(val_noisy), val_labels)
        print(
            f"epoch {epoch + 1:2d}/{epochs}  loss {loss_sum / len(maps):.4f}  "
            f"train_acc {correct / len(maps):.4f}  "
            f"val clean acc {clean_r.mean():.4f} min {clean_r.min():.3f}  "
            f"noisy acc {noisy_r.mean():.4f} min {noisy_r.min():.3f} "
            f"[{' '.join(f'{r:.3f}' for r in noisy_r)}]  {time.perf_counter() - started:.0f} s",
            flush=True,
        )
    raw = to_classifier(network)
    offsets = fit_logit_offsets(raw.logits(val_maps), raw.logits(val_noisy), val_labels)
    classifier = to_classifier(network, offsets)
    print(f"logit offsets ({', '.join(TERRAIN_CLASSES)}): {np.round(offsets, 2).tolist()}")
    clean_r = recalls(classifier.classify(val_maps), val_labels)
    noisy_r = recalls(classifier.classify(val_noisy), val_labels)
    print(f"validation recall clean [{' '.join(f'{r:.3f}' for r in clean_r)}]")
    print(f"validation recall noisy [{' '.join(f'{r:.3f}' for r in noisy_r)}]")
    wall_s = time.perf_counter() - started
    classifier.save(
        out,
        seed=str(seed),
        maps_per_class=str(maps_per_class),
        epochs=str(epochs),
        conv_channels=",".join(str(c) for c in CONV_CHANNELS),
        hidden_sizes=",".join(str(h) for h in HIDDEN_SIZES),
        logit_offsets=",".join(f"{o:.2f}" for o in offsets),
        train_wall_s=f"{wall_s:.0f}",
    )
    print(
        f"weights={out} size_kb={out.stat().st_size / 1024:.0f} "
        f"val_clean_min_recall={clean_r.min():.4f} val_noisy_min_recall={noisy_r.min():.4f} "
        f"wall_s={wall_s:.0f}"
    )
    return classifier


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--maps-per-class", type=int, default=12000, help="training maps per class")
    parser.add_argument("--epochs", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=DEFAULT_WEIGHTS_PATH, help="weights file to write")
    args = parser.parse_args(argv)
    if args.maps_per_class < 1 or args.epochs < 1:
        parser.error("--maps-per-class and --epochs must be >= 1")
    train(args.maps_per_class, args.epochs, args.seed, args.out)


if __name__ == "__main__":
    main()
