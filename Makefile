# Every entry point of the project. Each target installs what it needs first:
# `make setup` is idempotent and is a no-op (seconds) when nothing changed.
SHELL := /bin/bash
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
WS := ros2_ws
INSTALL := $(WS)/install
VENV_STAMP := $(VENV)/.requirements.stamp
SOURCE_PTH_STAMP := $(VENV)/.source_pth.stamp
WS_STAMP := $(INSTALL)/.colcon.stamp
WS_SOURCES := $(shell find $(WS)/src -type f -not -path '*/__pycache__/*' -not -name '*.pyc' 2>/dev/null)
# Run a command with the colcon install sourced (ROS wheels + our packages).
ROS_RUN := ./scripts/with_ros.sh

ARGS ?=
TASK ?= flat
POLICY ?= policies/solo12_flat
# eval-terrain scores the rough bundle unless POLICY=... is given on the command line.
TERRAIN_POLICY ?= $(if $(filter command line,$(origin POLICY)),$(POLICY),policies/solo12_rough)
# make sim / drive-check run policy_node's default bundle unless POLICY=... is given; make teleop
# reads its command ranges from the same bundle.
SIM_POLICY_ARG := $(if $(filter command line,$(origin POLICY)),--policy $(POLICY))
SIM ?= mujoco

.PHONY: setup demo sim teleop drive-check test lint train train-gpus gpu-check train-classifier bench-model measure-widths bench-sim bench-train bench-policy bench-loop bench-host bench-heightmap stress \
	eval eval-mujoco eval-terrain eval-classifier eval-table eval-widths eval-table-vi eval-fig5 clean

setup: $(VENV_STAMP) $(SOURCE_PTH_STAMP) $(WS_STAMP)

$(VENV_STAMP): requirements.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip==24.3.1 setuptools==79.0.1 wheel==0.45.1
	$(PY) -m pip install --quiet -r requirements.txt
	@touch $@

# Training and the unit tests import the ROS-free cores straight from source; a new package
# (a new package.xml) rewrites the list.
$(SOURCE_PTH_STAMP): $(VENV_STAMP) scripts/write_source_pth.py $(wildcard $(WS)/src/*/package.xml)
	$(PY) scripts/write_source_pth.py
	@touch $@

$(WS_STAMP): $(VENV_STAMP) $(WS_SOURCES)
	cd $(WS) && ../$(VENV)/bin/colcon --log-base log build --base-paths src \
		--build-base build --install-base install --event-handlers console_direct- console_start_end-
	@touch $@

demo: setup
	$(ROS_RUN) $(PY) -m solo12_sim.bringup $(ARGS)

sim: setup
	$(ROS_RUN) $(PY) -m solo12_sim.bringup --commands external $(SIM_POLICY_ARG) $(ARGS)

teleop: setup
	./scripts/ros2 run solo12_teleop teleop_keyboard --ros-args -p policy:=$(POLICY) $(ARGS)

drive-check: setup
	$(ROS_RUN) $(PY) -m solo12_sim.drive_check $(SIM_POLICY_ARG) $(ARGS)

test: setup
	$(ROS_RUN) $(PY) -m pytest tests $(ARGS)

# ruff, then the import rules (pyproject.toml [tool.importlinter]: the packages' floors, no cycles).
lint: setup
	$(VENV)/bin/ruff check . && $(VENV)/bin/ruff format --check . && $(VENV)/bin/lint-imports

train: setup
	$(PY) -m training.train --task $(TASK) $(ARGS)

# Data-parallel PPO on GPUS GPUs of this machine: rsl_rl's multi-GPU runner under torchrun, each
# rank MuJoCo Warp on its own GPU (training/distributed.py). ARGS as for make train.
GPUS ?= 1
train-gpus: setup
	$(VENV)/bin/torchrun --standalone --nproc-per-node $(GPUS) -m training.train --task $(TASK) \
		--backend warp --device cuda $(ARGS)

# On a machine with an NVIDIA GPU: Warp bench-train at 1024/4096/16384 envs, the flat task trained
# on the GPU and scored, bench-host and bench-loop; last line key=value (scripts/gpu_check.sh).
gpu-check:
	bash scripts/gpu_check.sh $(ARGS)

# Writes the learned terrain classifier's shipped weights (solo12_terrain_classifier/weights/) unless ARGS="--out PATH".
train-classifier: setup
	$(PY) -m training.train_classifier $(ARGS)

eval-mujoco: setup
	$(PY) -m evaluation.eval_mujoco --policy $(POLICY) $(ARGS)

eval-terrain: setup
	$(PY) -m evaluation.eval_terrain --policy $(TERRAIN_POLICY) $(ARGS)

eval-classifier: setup
	$(PY) -m solo12_terrain_classifier.evaluate $(ARGS)

bench-heightmap: setup
	$(PY) -m solo12_terrain_classifier.bench_heightmap $(ARGS)

bench-model: setup
	$(PY) -m solo12_description.measure $(ARGS)

measure-widths: setup
	$(PY) -m solo12_description.measure --widths $(ARGS)

bench-sim: setup
	$(ROS_RUN) $(PY) -m solo12_sim.bench_sim $(ARGS)

bench-train: setup
	$(PY) -m training.bench_train $(ARGS)

bench-policy: setup
	$(PY) -m solo12_policy.bench_inference --policy $(POLICY) $(ARGS)

bench-loop: setup
	$(ROS_RUN) $(PY) -m solo12_sim.bench_loop $(ARGS)

stress: setup
	$(ROS_RUN) $(PY) -m solo12_sim.stress $(ARGS)

bench-host: setup
	$(PY) -m solo12_policy.bench_host_timing $(ARGS)

eval: setup
	$(ROS_RUN) $(PY) -m evaluation.table_iv --policy $(POLICY) --sim $(SIM) $(ARGS)

eval-table: setup
	$(ROS_RUN) $(PY) -m evaluation.make_tables $(ARGS)

eval-widths: setup
	$(ROS_RUN) $(PY) -m evaluation.corridor_widths $(ARGS)

eval-table-vi: setup
	$(ROS_RUN) $(PY) -m evaluation.table_vi $(ARGS)

eval-fig5: setup
	$(ROS_RUN) $(PY) -m evaluation.fig5 $(ARGS)

clean:
	rm -rf $(WS)/build $(WS)/install $(WS)/log
