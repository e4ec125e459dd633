"""The lockstep PyBullet runner: the stack's cores (SimWorld, SafetyStateMachine, PolicyRuntime,
HeightMapSampler) on one simulated clock walk the shipped policy, and a bridge fault that is not
a fall is an error, never a number."""

import numpy as np
from solo12_policy.bundle import load_bundle
from solo12_policy.shipped_policy import default_policy_dir
from solo12_terrain_classifier.courses import load_course

from evaluation import table_iv
from evaluation.protocol import plan_attempts
from evaluation.pybullet_lockstep import POLICY_WARMUP_MS, run_row_pybullet_lockstep

WALK_S = 4.0


def test_the_shipped_policy_walks_towards_the_goal_from_a_moved_start():
    bundle = load_bundle(default_policy_dir())
    course = load_course("planar")
    plan = plan_attempts(course, 2, seed=7)[1]  # attempt 1: a moved start pose
    assert plan.start_pose != course.start_pose
    row = run_row_pybullet_lockstep(
        bundle, course, [plan], "planar", progress=lambda _: None, max_time_s=WALK_S
    )
    (record,) = row.attempts
    assert record.error == "" and record.result is not None, record.error
    start_distance = float(np.hypot(*(np.array(course.goal_xy) - plan.start_pose[:2])))
    # 0.4-0.6 m/s for 4 s: well over a metre closer, on its feet (a timeout, not a failure event).
    assert record.result.outcome == "timeout", record.result
    assert record.result.final_distance_to_goal_m < start_distance - 1.0, record.result


class JumpingPolicy:
    """The shipped policy until walking, then targets that jump 2 x clip x scale every tick."""

    def __init__(self, bundle, calm_ticks: int) -> None:
        self.inner = bundle
        self.term_names, self.action_clip = bundle.term_names, bundle.action_clip
        self.calls, self.calm_ticks = 0, calm_ticks

    def act(self, obs):
        self.calls += 1
        if self.calls <= self.calm_ticks:
            return self.inner.act(obs)
        return np.full(12, self.action_clip * (1.0 if self.calls % 2 else -1.0))


def test_a_bridge_fault_that_is_no_fall_is_an_error_not_an_outcome():
    bundle = load_bundle(default_policy_dir())
    course = load_course("planar")
    plan = plan_attempts(course, 1, seed=7)[0]
    calm = POLICY_WARMUP_MS // 10 + 5  # the warm-up while standing, then a few walking ticks
    policy = JumpingPolicy(bundle, calm)
    row = run_row_pybullet_lockstep(policy, course, [plan], "planar", progress=lambda _: None, max_time_s=3.0)
    (record,) = row.attempts
    assert record.result is None and record.outcome == "error"
    assert record.error.startswith("bridge damping, not a fall: implausible joint_targets"), record.error


def test_latency_is_refused_outside_lockstep(capsys):
    args = ["--policy", str(default_policy_dir()), "--sim", "mujoco", "--latency-ms", "5", "--rows", "planar"]
    assert table_iv.main(args) == 2
    assert "--latency-ms" in capsys.readouterr().err
