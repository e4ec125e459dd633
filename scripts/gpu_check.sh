#!/usr/bin/env bash
# The GPU training path's figures, for a machine with an NVIDIA GPU (issue 16), in < 10 minutes:
#   1. bench-train on MuJoCo Warp + PPO on the GPU at 1024, 4096 and 16384 envs, the adaptive
#      task at 4096, and the CPU path's default bench-train on the same machine;
#   2. the flat task trained from scratch on the GPU (4096 envs, capped at 5 minutes), then
#      eval-mujoco on its bundle;
#   3. bench-host and bench-loop: the 100 Hz loop on a machine without this VM's host stalls.
# Each step prints its wall-clock; the last line gathers the figures as key=value.
#
#   bash scripts/gpu_check.sh [--offline WHEELS] [OUT_DIR]     (OUT_DIR default /tmp/gpu_check)
#
# Default: `make setup` first (the project's venv; needs the package registries).
# --offline WHEELS: a machine without registries that has Python with CUDA torch (this
# workplace's GPU machine): the wheels scripts/device_wheels.sh prepared, reassembled from their
# parts in WHEELS/part*/ and installed into /tmp/site; bench-loop needs the whole ROS 2 stack,
# which cannot be carried there (pybullet 3.2.7 has no cp312 wheel; the ROS wheels' closure
# needs sdists, empy), so it is skipped with that reason.
set -euo pipefail
cd "$(dirname "$0")/.."
offline=""
if [[ ${1:-} == --offline ]]; then
  offline=$2
  shift 2
fi
out=${1:-/tmp/gpu_check}
mkdir -p "$out"
export PYTHONUNBUFFERED=1
if [[ -n $offline ]]; then
  PY=python3
  site=/tmp/site
  mkdir -p "$site" /tmp/device_wheels
  mapfile -t chunks < <(find "$offline" -name 'chunk*' -printf '%f %p\n' | sort | cut -d' ' -f2)
  cat "${chunks[@]}" | tar -x -C /tmp/device_wheels
  "$PY" -m pip install -q --no-index --no-deps --no-compile --upgrade --target "$site" /tmp/device_wheels/*.whl
  (cd "$site" && unzip -q -o /tmp/device_wheels/example_robot_data_solo.zip)
  sources=$(ls -d "$PWD"/ros2_ws/src/* | tr '\n' ':')
  export PYTHONPATH="$site:$PWD:$sources${PYTHONPATH:-}"
  ROS_RUN=""
else
  make setup >"$out/setup.log" 2>&1 || { tail -20 "$out/setup.log"; exit 1; }
  PY=.venv/bin/python
  ROS_RUN=./scripts/with_ros.sh
fi
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader || true
"$PY" -c "import torch, warp, mujoco_warp; print('torch', torch.__version__, 'cuda', torch.cuda.is_available(), 'warp', warp.__version__)"

summary=()
timed() { # timed NAME LOG CMD...: run, print its last line and wall-clock, keep the log
  local name=$1 log=$2 start end wall
  shift 2
  start=$(date +%s.%N)
  if ! "$@" >"$out/$log" 2>&1; then
    echo "$name FAILED ($*): last lines of $out/$log"
    tail -20 "$out/$log"
    summary+=("${name}_failed=1")
    return 0
  fi
  end=$(date +%s.%N)
  wall=$("$PY" -c "print(round($end - $start, 1))")
  echo "$name wall_s=$wall: $(tail -1 "$out/$log")"
  summary+=("${name}_wall_s=$wall")
}
last_value() { # last_value LOG KEY: KEY's value in the log's last line
  tail -1 "$out/$1" | tr ' ' '\n' | sed -n "s/^$2=//p"
}

for envs in 1024 4096 16384; do
  timed "bench_warp_$envs" "bench_$envs.log" "$PY" -m training.bench_train \
    --backend warp --device cuda --envs "$envs" --steps 100 --iterations 2
  summary+=("collect_steps_per_s_$envs=$(last_value "bench_$envs.log" collect_steps_per_s)")
  summary+=("train_steps_per_s_$envs=$(last_value "bench_$envs.log" train_steps_per_s)")
done

# The paper's task (height map, terrain matrix, adaptive rewards) on the GPU at 4096 envs.
timed bench_warp_adaptive_4096 bench_adaptive_4096.log "$PY" -m training.bench_train \
  --backend warp --device cuda --task adaptive --envs 4096 --steps 50 --iterations 1
summary+=("adaptive_collect_steps_per_s_4096=$(last_value bench_adaptive_4096.log collect_steps_per_s)")
# The CPU path's default run on the same machine (its 16 cores: 8 rollout threads).
timed bench_cpu bench_cpu.log "$PY" -m training.bench_train --threads 8
summary+=("cpu_collect_steps_per_s=$(last_value bench_cpu.log collect_steps_per_s)")

# Flat task from scratch: 300 iterations x 4096 envs x 24 steps = 29.5M env-steps (the shipped
# CPU flat bundle: 300 x 1024 x 24). Capped at 5 minutes, the issue's bar.
timed train_flat train_flat.log timeout --kill-after=10 300 "$PY" -m training.train --task flat \
  --backend warp --device cuda --envs 4096 --iterations 300 --save-interval 100 \
  --out "$out/solo12_flat_warp" --log-root "$out/logs"
if [[ -f "$out/solo12_flat_warp/metadata.json" ]]; then
  timed eval_flat eval_flat.log "$PY" -m evaluation.eval_mujoco --policy "$out/solo12_flat_warp"
  summary+=("flat_falls=$(last_value eval_flat.log falls)")
  summary+=("flat_lin_vel_err_mps=$(last_value eval_flat.log lin_vel_err_mps)")
fi

timed bench_host bench_host.log "$PY" -m solo12_policy.bench_host_timing
for key in host_period_err_p99_ms host_period_err_max_ms; do
  summary+=("$key=$(last_value bench_host.log $key)")
done
if [[ -n $ROS_RUN ]]; then
  timed bench_loop bench_loop.log "$ROS_RUN" "$PY" -m solo12_sim.bench_loop
  for key in period_err_p99_ms period_err_max_ms latency_p99_ms; do
    summary+=("$key=$(last_value bench_loop.log $key)")
  done
else
  echo "bench_loop skipped: --offline has no ROS 2 stack (pybullet 3.2.7 has no cp312 wheel, the ROS wheels' closure needs sdists)"
  summary+=("bench_loop_skipped=1")
fi
echo "${summary[*]}"
