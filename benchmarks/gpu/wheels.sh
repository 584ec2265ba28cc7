#!/usr/bin/env bash
# The .whl folder that benchmarks/gpu/bench.sh carries to the device, in one command (run here, not there):
# ../shared/tools/gpu-wheels.sh's wheels, plus what the comparison's summary imports and the device image
# lacks or holds at a version arch cannot import with (rliable 1.2.0, an sdist built to a wheel; arch 7.2.0;
# pandas 2.3.3), less what neither `import mujoco` nor mjx loads (mujoco-studio, its wasm, pyopengl), so the
# carry stays under its 64 MiB. statsmodels and patsy, which `import arch.bootstrap` loads, and matplotlib are
# in the device image (the device library's KINDS.md lists its packages, read 2026-11-17), so they stay out.
# Usage: bash benchmarks/gpu/wheels.sh
set -eu
cd "$(dirname "$0")/../.."
bash ../shared/tools/gpu-wheels.sh
py312=(--no-deps --only-binary=:all: --python-version 3.12 --implementation cp --platform manylinux_2_28_x86_64
       --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 -d .whl)
python3 -m pip download -q "${py312[@]}" arch==7.2.0 pandas==2.3.3
python3 -m pip wheel -q --no-deps -w .whl rliable==1.2.0  # pure Python: one wheel serves 3.12
rm -f .whl/mujoco_studio-*.whl .whl/mujoco_studio_wasm-*.whl .whl/PyOpenGL-*.whl .whl/pyopengl-*.whl
size=$(du -sm .whl | cut -f1)
ls .whl
echo ".whl: ${size} MiB (the carry holds 64 MiB in all)"
[ "$size" -lt 64 ] || { echo "error: .whl is ${size} MiB, over the carry's 64 MiB; drop a wheel the run does not import" >&2; exit 1; }
