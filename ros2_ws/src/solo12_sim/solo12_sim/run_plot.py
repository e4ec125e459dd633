"""PNG of a run: commanded vs measured vx and yaw rate over time, terrain class as a band.

Like the paper's Fig. 5 (velocity tracking in PyBullet), with a coloured band
under the curves that shows which terrain class the classifier reported.
Uses matplotlib's Agg backend: no display needed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from solo12_terrain_classifier.classes import TERRAIN_CLASSES

from solo12_sim.run_metrics import RunRecord

_CLASS_COLOURS = dict(
    zip(TERRAIN_CLASSES, ("#d9d9d9", "#fdd49e", "#c7e9c0", "#c6dbef", "#fcbba1", "#dadaeb"), strict=False)
)
_UNKNOWN_COLOUR = "#ffffff"


def terrain_spans(t_s: np.ndarray, terrain: list[str]) -> list[tuple[float, float, str]]:
    """(start, end, class) runs of equal consecutive class names."""
    spans: list[tuple[float, float, str]] = []
    if len(t_s) == 0:
        return spans
    start = 0
    for i in range(1, len(t_s) + 1):
        if i == len(t_s) or terrain[i] != terrain[start]:
            end = t_s[i] if i < len(t_s) else t_s[-1]
            spans.append((float(t_s[start]), float(end), terrain[start]))
            start = i
    return spans


def write_tracking_plot(record: RunRecord, path: Path, title: str = "SOLO12 velocity tracking") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    t = np.asarray(record.t_s, dtype=np.float64)
    cmd = np.asarray(record.cmd, dtype=np.float64).reshape(-1, 3)
    meas = np.asarray(record.meas, dtype=np.float64).reshape(-1, 3)
    spans = terrain_spans(t, record.terrain)

    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(10, 6))
    rows = ((0, "vx [m/s]", "v_x"), (2, "yaw rate [rad/s]", "omega_yaw"))
    for ax, (column, ylabel, symbol) in zip(axes, rows, strict=True):
        for start, end, name in spans:
            ax.axvspan(start, end, color=_CLASS_COLOURS.get(name, _UNKNOWN_COLOUR), alpha=0.8, lw=0)
        ax.plot(t, meas[:, column], color="tab:blue", lw=1.0, label=f"measured {symbol}")
        ax.plot(t, cmd[:, column], color="black", lw=1.5, ls="--", label=f"commanded {symbol}")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    seen = list(dict.fromkeys(name for _, _, name in spans))
    band_handles = [
        Patch(color=_CLASS_COLOURS.get(n, _UNKNOWN_COLOUR), label=f"terrain: {n or '?'}") for n in seen
    ]
    line_handles, _ = axes[0].get_legend_handles_labels()
    axes[0].legend(handles=line_handles + band_handles, loc="upper right", fontsize=8)
    axes[1].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
