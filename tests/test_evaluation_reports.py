"""Report plumbing: README sections, the Table IV markdown with missing bundles, Table VI figures."""

import json

import numpy as np
import pytest
from solo12_policy import obs_spec
from solo12_policy.bundle import save_bundle

from evaluation import make_tables, table_vi
from evaluation.paper_reference import TABLE_IV_ROWS
from evaluation.protocol import AttemptPlan
from evaluation.pybullet_runner import merge_node_params, parse_node_param
from evaluation.report_readme import update_section
from evaluation.results import AttemptRecord, RowResult, summary_line
from evaluation.scoring import AttemptResult


def _row(key, outcomes, sim="mujoco"):
    plan = AttemptPlan(0, (1.0, 0.0, 0.0), 0.5, 0.0, 0.0)
    attempts = []
    for outcome in outcomes:
        if outcome == "error":
            attempts.append(AttemptRecord(plan, None, "stack failed"))
        else:
            success = outcome == "success"
            time_s = 5.0 if success else None
            attempts.append(AttemptRecord(plan, AttemptResult(success, outcome, time_s, 1.0)))
    return RowResult(key, key, sim, attempts)


def test_row_line_counts_outcomes_and_errors_are_failures():
    row = _row("planar", ["success", "fell", "base_contact", "off_course", "stuck", "error"])
    assert row.success_rate == pytest.approx(1 / 6)  # an attempt that could not run is no success
    line = row.line()
    assert line.startswith(
        "row=planar course=planar success=0.17 (1/6) success=1 fell=1 base_contact=1 off_course=1 "
        "stuck=1 timeout=0 error=1"
    )
    assert "mean_time_to_goal_s=5.0" in line and "first_error='stack failed'" in line
    assert RowResult.from_json(row.to_json()).outcome_counts() == row.outcome_counts()


def test_table_cell_counts_stack_errors_in_words():
    def entry(outcomes):
        return {"status": "ok", "rows": {"planar": _row("planar", outcomes).to_json()}}

    assert make_tables.cell(entry(["success", "fell"]), "planar") == "50% (1/2)"
    assert make_tables.cell(entry(["success", "error"]), "planar") == "50% (1/2), 1 stack error"
    assert make_tables.cell(entry(["error", "error"]), "planar") == "0% (0/2), 2 stack errors"
    assert make_tables.cell(entry(["success"]), "stairs") == "not run"
    assert make_tables.cell(None, "planar") == "not run"


def test_failures_by_outcome_list_base_contact():
    entry = {
        "status": "ok",
        "rows": {"planar": _row("planar", ["success", "base_contact", "stuck"]).to_json()},
    }
    assert make_tables.failures_cell(entry, "planar") == "base_contact 1, stuck 1"
    assert make_tables.failures_cell(entry, "stairs") == "-"
    assert make_tables.failures_cell({"status": "not trained", "rows": {}}, "planar") == "-"
    ok = {"status": "ok", "rows": {"planar": _row("planar", ["success", "error"]).to_json()}}
    assert make_tables.failures_cell(ok, "planar") == "-"  # errors are in the main table's cell


def test_summary_line_reads_the_all_continuously_row():
    rows = [_row("planar", ["success"]), _row("all", ["success", "fell", "fell", "fell"])]
    assert summary_line("p", "mujoco", rows) == "policy=p sim=mujoco all_continuously_success=0.25"
    assert summary_line("p", "mujoco", rows[:1]) == "policy=p sim=mujoco all_continuously_success=nan"
    mine = _row("my_course", ["success", "base_contact"])
    assert summary_line("p", "mujoco", [], course=mine) == (
        "policy=p sim=mujoco all_continuously_success=nan course=my_course course_success=0.50"
    )


def test_readme_sections_are_replaced_one_at_a_time(tmp_path):
    readme = tmp_path / "README.md"
    update_section("table_vi", "Table VI", ["- first"], readme=readme)
    update_section("table_iv", "Table IV", ["- iv"], readme=readme)
    update_section("table_vi", "Table VI", ["- second"], readme=readme)
    text = readme.read_text()
    assert "- iv" in text and "- second" in text and "- first" not in text
    assert text.index("section:table_iv") < text.index("section:table_vi")  # fixed order
    with pytest.raises(ValueError):
        update_section("nonsense", "x", [], readme=readme)


def test_table_iv_markdown_says_not_trained_instead_of_numbers():
    ok_rows = {"planar": _row("planar", ["success", "fell"]).to_json()}
    results = {
        "attempts": 2,
        "seed": 7,
        "rows": ["planar"],
        "sims": {
            "mujoco": {
                "baseline": {
                    "policy": "policies/solo12_baseline",
                    "status": "not trained",
                    "reason": "",
                    "rows": {},
                },
                "heightmap": {
                    "policy": "x",
                    "status": "cannot run",
                    "reason": "joint order differs",
                    "rows": {},
                },
                "adaptive": {
                    "policy": "policies/solo12_adaptive",
                    "status": "ok",
                    "reason": "",
                    "rows": ok_rows,
                },
            }
        },
    }
    text = make_tables.render_markdown(results, ["- command: `x`"])
    planar = next(line for line in text.splitlines() if line.startswith("| Planar Terrain"))
    cells = [c.strip() for c in planar.strip("|").split("|")]
    paper = TABLE_IV_ROWS[0].paper_percent["isaacgym"]
    assert cells == [
        "Planar Terrain",
        f"{paper[0]}%",
        "not trained",
        f"{paper[1]}%",
        "cannot run",
        f"{paper[2]}%",
        "50% (1/2)",
    ]
    assert "joint order differs" in text
    failures = [line for line in text.splitlines() if line.startswith("| Planar Terrain")][1]
    assert [c.strip() for c in failures.strip("|").split("|")] == ["Planar Terrain", "-", "-", "fell 1"]
    assert "base_contact" in text
    assert "Inclined" not in text  # rows not run are not shown
    assert "PyBullet (ROS stack)" not in text  # nor simulators


def test_table_vi_figures_from_policy_node_diagnostics():
    diag = {
        "inference_ms_median": "0.080",
        "inference_ms_p99": "0.200",
        "inference_ms_max": "1.500",
        "inference_count": "500",
        "loop_hz": "99.50",
        "period_err_ms_max": "2.500",
    }
    timing = table_vi.timing_from_diagnostics(diag)
    assert timing.nn_avg_is_median  # no inference_ms_mean in these diagnostics
    assert timing.nn_ms_avg == 0.08 and timing.nn_ms_peak == 1.5
    # Slowest tick: 10 ms + 2.5 ms = 12.5 ms -> 80 Hz.
    assert timing.loop_hz_worst == pytest.approx(80.0)
    # 0.08 ms of a 1 / 99.5 Hz = 10.05 ms period: 0.796 %.
    assert timing.nn_percent_of_loop == pytest.approx(0.796, abs=1e-3)
    with_mean = table_vi.timing_from_diagnostics({**diag, "inference_ms_mean": "0.100"})
    assert with_mean.nn_ms_avg == 0.1 and not with_mean.nn_avg_is_median
    with pytest.raises(ValueError, match="lack timing"):
        table_vi.timing_from_diagnostics({"loop_hz": "100"})
    with pytest.raises(ValueError, match="no joint_targets"):
        table_vi.timing_from_diagnostics({**diag, "inference_count": "0"})


def test_table_vi_average_and_worst_over_runs():
    a = table_vi.RunTiming(0.1, 1.0, 100.0, 80.0, False, 500)
    b = table_vi.RunTiming(0.3, 2.0, 98.0, 50.0, False, 500)
    agg = table_vi.aggregate([a, b])
    assert agg["average"][:4] == pytest.approx((0.2, 1.5, 99.0, 65.0))
    assert agg["worst"][:4] == (0.3, 2.0, 98.0, 50.0)


def test_node_parameters_from_the_command_line():
    assert parse_node_param("pd_bridge_node:joint_state_timeout_s=0.05") == (
        "pd_bridge_node",
        "joint_state_timeout_s",
        0.05,
    )
    assert parse_node_param("sim_node:gui=true") == ("sim_node", "gui", True)
    assert parse_node_param("policy_node:stats_window_ticks=500")[2] == 500
    with pytest.raises(ValueError, match="NODE:NAME=VALUE"):
        parse_node_param("joint_state_timeout_s=0.05")
    merged = merge_node_params(
        {"sim_node": {"gui": False}}, {"sim_node": {"seed": 3}, "policy_node": {"x": 1}}
    )
    assert merged == {"sim_node": {"gui": False, "seed": 3}, "policy_node": {"x": 1}}


def test_readme_command_line_reads_as_typed():
    from evaluation.report_readme import REPO_ROOT, command_line, relative

    argv = [str(REPO_ROOT / "evaluation" / "make_tables.py"), "--sims", "mujoco", "--rows", "all but"]
    assert command_line(argv) == "python -m evaluation.make_tables --sims mujoco --rows 'all but'"
    assert relative(REPO_ROOT / "policies" / "solo12_flat") == "policies/solo12_flat"
    assert relative("/elsewhere/bundle") == "/elsewhere/bundle"


def test_only_reruns_the_named_column_and_keeps_the_rest(tmp_path, monkeypatch):
    calls = []

    def fake_evaluate(policy, sim, rows, attempts, seed, progress=None, node_params=None):
        calls.append((policy, tuple(rows)))
        outcome = "success" if len(calls) <= 2 else "fell"
        return [_row(key, [outcome] * attempts, sim) for key in rows]

    monkeypatch.setattr(make_tables, "evaluate_bundle", fake_evaluate)
    bundles = ["--baseline", "policies/solo12_flat", "--heightmap", "policies/solo12_rough"]
    bundles += ["--adaptive", str(tmp_path / "missing"), "--no-extras"]
    common = [*bundles, "--sims", "mujoco", "--attempts", "2", "--out", str(tmp_path)]
    assert make_tables.main([*common, "--rows", "planar"]) == 0
    assert len(calls) == 2  # baseline and heightmap; adaptive is not trained
    assert (
        make_tables.main([*common, "--rows", "planar_obstacles", "--keep-existing", "--only", "baseline"])
        == 0
    )
    assert len(calls) == 3 and calls[-1][1] == ("planar_obstacles",)
    columns = json.loads((tmp_path / "table_iv.json").read_text())["sims"]["mujoco"]
    assert sorted(columns["baseline"]["rows"]) == ["planar", "planar_obstacles"]  # planar kept
    assert sorted(columns["heightmap"]["rows"]) == ["planar"]  # column kept as it was
    assert columns["adaptive"]["status"] == "not trained"
    text = (tmp_path / "table_iv.md").read_text()
    assert "then columns baseline (re)run by:" in text
    assert "50%" not in text and "100% (2/2)" in text and "0% (0/2)" in text
    assert make_tables.main([*common, "--keep-existing", "--only", "nonesuch"]) == 2


def test_training_note_keeps_the_task_name_whole_and_shortens_the_commit(tmp_path):
    n = obs_spec.obs_size(obs_spec.BASELINE_OBS_TERMS)
    training = {"task": "heightmap_stumble", "iterations": 4951, "commit": "32a3c9d3e08d" + "0" * 28}
    bundle = save_bundle(
        tmp_path / "bundle",
        [(np.zeros((n, 12)), np.zeros(12))],
        term_names=obs_spec.BASELINE_OBS_TERMS,
        metadata_extra=training,  # save_bundle files it under "training"
        action_clip=10.0,
    )
    assert make_tables.training_note(bundle) == "task heightmap_stumble, iterations 4951, commit 32a3c9d3e08d"
