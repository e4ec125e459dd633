"""The paper's own figures (Table IV success rates, Table VI timing), once, for the reports.

Copied from the paper (shared/paper/adaptive_rewards_solo12.md, Tables IV and VI) so the
generated tables can print them beside ours; nothing here is measured.
"""

from __future__ import annotations

from dataclasses import dataclass

# Ablation columns of Table IV, in the paper's order.
VARIANTS = ("baseline", "heightmap", "adaptive")
VARIANT_LABELS = {"baseline": "Baseline", "heightmap": "+Height Map", "adaptive": "Ours"}
# Platforms of Table IV; our MuJoCo stands where the paper trained and evaluated in IsaacGym.
PAPER_PLATFORMS = ("isaacgym", "pybullet", "real")
PLATFORM_OF_SIM = {"mujoco": "isaacgym", "pybullet": "pybullet"}
PLATFORM_LABELS = {"isaacgym": "IsaacGym", "pybullet": "PyBullet", "real": "Real world"}


@dataclass(frozen=True)
class TableIVRow:
    key: str  # our row id
    label: str  # the paper's row label
    course: str  # solo12_terrain_classifier course name
    paper_percent: dict[str, tuple[int, int, int]]  # platform -> (baseline, +height map, ours) in %


TABLE_IV_ROWS: tuple[TableIVRow, ...] = (
    TableIVRow(
        "planar",
        "Planar Terrain",
        "planar",
        {"isaacgym": (100, 100, 100), "pybullet": (100, 100, 100), "real": (100, 100, 100)},
    ),
    TableIVRow(
        "planar_obstacles",
        "Planar with Random Obstacles",
        "planar_obstacles",
        {"isaacgym": (60, 100, 100), "pybullet": (60, 80, 100), "real": (60, 100, 100)},
    ),
    TableIVRow(
        "inclines_stairs",
        "Inclined Terrain & Stairs",
        "inclines_stairs",
        {"isaacgym": (0, 80, 100), "pybullet": (0, 60, 60), "real": (0, 60, 60)},
    ),
    TableIVRow(
        "trench_bridge",
        "Trench/Bridge",
        "trench_bridge",
        {"isaacgym": (0, 0, 90), "pybullet": (0, 0, 80), "real": (0, 0, 80)},
    ),
    TableIVRow(
        "all_but_inclines",
        "All but Inclines/Stairs Continuously",
        "all_but_inclines",
        {"isaacgym": (0, 0, 90), "pybullet": (0, 0, 90), "real": (0, 0, 80)},
    ),
    TableIVRow(
        "all",
        "All Continuously",
        "all",
        {"isaacgym": (0, 0, 100), "pybullet": (0, 0, 80), "real": (0, 0, 40)},
    ),
)
ROWS_BY_KEY = {row.key: row for row in TABLE_IV_ROWS}
ALL_CONTINUOUSLY = "all"


def row(key: str) -> TableIVRow:
    if key not in ROWS_BY_KEY:
        raise KeyError(f"unknown Table IV row {key!r}; rows are {', '.join(ROWS_BY_KEY)}")
    return ROWS_BY_KEY[key]


# Table VI, "5-5 tests with a duration of 5 seconds": (NN time avg ms, NN time peak ms,
# control loop frequency avg Hz, control loop frequency peak Hz, NN % of loop).
TABLE_VI_COLUMNS = ("nn_ms_avg", "nn_ms_peak", "loop_hz_avg", "loop_hz_peak", "nn_percent_of_loop")
TABLE_VI_PAPER: dict[str, dict[str, tuple[float, float, float, float, float]]] = {
    "average": {
        "Simulation": (0.43, 2.11, 2326.0, 474.0, 43.0),
        "Hardware": (0.17, 1.68, 5882.0, 595.0, 17.0),
    },
    "worst": {
        "Simulation": (63.48, 19.40, 14.60, 50.55, 98.0),
        "Hardware": (3.12, 0.32, 320.51, 3125.00, 19.0),
    },
}
