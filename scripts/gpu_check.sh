#!/usr/bin/env bash
# The GPU training path's figures, for a machine with an NVIDIA GPU (issue 16), in < 10 minutes:
#   1. make bench-train on MuJoCo Warp + PPO on the GPU at 1024, 4096 and 16384 envs;
#   2. the flat task trained from scratch on the GPU (4096 envs), then make eval-mujoco on it;
#   3. make bench-host and make bench-loop: the 100 Hz loop on a machine without this VM's stalls.
# Each step prints its wall-clock; the last line gathers the figures as key=value.
#
#   bash scripts/gpu_check.sh [OUT_DIR]      (default /tmp/gpu_check; logs and the flat bundle)
#
# Needs what `make setup` installs (it runs it first: a no-op once done), and CUDA.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-/tmp/gpu_check}
mkdir -p "$out"
export PYTHONUNBUFFERED=1
make setup >"$out/setup.log" 2>&1 || { tail -20 "$out/setup.log"; exit 1; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader || true

summary=()
timed() { # timed NAME LOG CMD...: run, print its last line and wall-clock, keep the log
  local name=$1 log=$2 start end
  shift 2
  start=$(date +%s.%N)
  if ! "$@" >"$out/$log" 2>&1; then
    echo "$name FAILED ($*): last lines of $out/$log"
    tail -20 "$out/$log"
    summary+=("${name}_failed=1")
    return 0
  fi
  end=$(date +%s.%N)
  local wall
  wall=$(python3 -c "print(round($end - $start, 1))")
  echo "$name wall_s=$wall: $(tail -1 "$out/$log")"
  summary+=("${name}_wall_s=$wall")
}
last_value() { # last_value LOG KEY: KEY's value in the log's last line
  tail -1 "$out/$1" | tr ' ' '\n' | sed -n "s/^$2=//p"
}

for envs in 1024 4096 16384; do
  timed "bench_warp_$envs" "bench_$envs.log" \
    make bench-train ARGS="--backend warp --device cuda --envs $envs --steps 100 --iterations 2"
  summary+=("collect_steps_per_s_$envs=$(last_value "bench_$envs.log" collect_steps_per_s)")
  summary+=("train_steps_per_s_$envs=$(last_value "bench_$envs.log" train_steps_per_s)")
done

# The CPU path's default run for comparison on the same machine (16 cores here: 8 rollout threads).
timed bench_cpu bench_cpu.log make bench-train ARGS="--threads 8"
summary+=("cpu_collect_steps_per_s=$(last_value bench_cpu.log collect_steps_per_s)")

# Flat task from scratch: 300 iterations x 4096 envs x 24 steps = 29.5M env-steps (the CPU flat
# bundle took 300 x 1024 x 24). Capped at 5 minutes, the issue's bar.
# (make train's command, without make: timeout then ends the trainer itself.)
timed train_flat train_flat.log timeout --kill-after=10 300 .venv/bin/python -m training.train --task flat \
  --backend warp --device cuda --envs 4096 --iterations 300 --save-interval 100 \
  --out "$out/solo12_flat_warp" --log-root "$out/logs"
if [[ -f "$out/solo12_flat_warp/metadata.json" ]]; then
  timed eval_flat eval_flat.log make eval-mujoco POLICY="$out/solo12_flat_warp"
  summary+=("flat_falls=$(last_value eval_flat.log falls)" "flat_lin_vel_err_mps=$(last_value eval_flat.log lin_vel_err_mps)")
fi

timed bench_host bench_host.log make bench-host
timed bench_loop bench_loop.log make bench-loop
for key in host_period_err_p99_ms host_period_err_max_ms; do
  summary+=("$key=$(last_value bench_host.log $key)")
done
for key in period_err_p99_ms period_err_max_ms latency_p99_ms; do
  summary+=("$key=$(last_value bench_loop.log $key)")
done
echo "${summary[*]}"
