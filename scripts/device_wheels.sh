#!/usr/bin/env bash
# Wheels for `scripts/gpu_check.sh --offline` on this workplace's GPU machine, which has Python
# 3.12 with CUDA torch 2.11 and tensorboard, onnx, GitPython's needs... but no package registry,
# and takes at most 64 MiB per call (the project's tree, ~17 MB, included). Downloads, with this
# machine's pip, the cp312 x86_64 wheels MuJoCo Warp training needs and the SOLO12 files of
# example-robot-data (6 MB of its 131 MB wheel), packs them into one tar and splits it into
# .device_wheels/part1 .. partN of 42 MiB (gitignored), one per device call:
#
#   bash scripts/device_wheels.sh
#   run(carry=[".device_wheels/part1"], command="true")   ... one call per part, back to back on
#   run(carry=[".device_wheels/partN"], command="bash scripts/gpu_check.sh --offline .device_wheels $OUT")
#
# (a warm machine keeps what earlier calls carried; training/README.md "GPU path").
set -euo pipefail
cd "$(dirname "$0")/.."
out=.device_wheels
rm -rf "$out"
mkdir -p "$out/wheels" "$out/erd"
PIP=${PIP:-.venv/bin/pip}
platforms=(--platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64
  --platform manylinux2014_x86_64 --platform manylinux1_x86_64)
# The project's pins (requirements.txt) and, for what the device lacks, this venv's versions.
"$PIP" download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp "${platforms[@]}" \
  -d "$out/wheels" \
  warp-lang==1.20.1 mujoco-warp==4.0.0 mujoco==4.0.1 mujoco-core==4.0.1 \
  rsl-rl-lib==5.5.1 tensordict==0.15.7 pyvers==0.2.3 glfw==2.11.1 pyopengl==4.0.0 zipp==4.1.2 \
  GitPython==3.2.1 gitdb==4.0.12 smmap==5.0.3 array-api-compat==1.16.0
"$PIP" download -q --no-deps --only-binary=:all: -d "$out/erd" example-robot-data==6.0.0
# Only SOLO12's files (and the dist-info solo12_description.urdf_source locates them by).
(cd "$out/erd" && unzip -q example_robot_data-*.whl \
  'cmeel.prefix/share/example-robot-data/robots/solo_description/*' 'example_robot_data-*.dist-info/*' &&
  zip -q -r ../wheels/example_robot_data_solo.zip cmeel.prefix example_robot_data-*.dist-info)
tar -c -C "$out/wheels" . | split -b 42M -d - "$out/chunk"
i=0
for chunk in "$out"/chunk*; do
  i=$((i + 1))
  mkdir -p "$out/part$i"
  mv "$chunk" "$out/part$i/"
done
rm -rf "$out/wheels" "$out/erd"
du -sh "$out"/part*
echo "parts=$i"
