#!/usr/bin/env bash
# The .whl (and .gl) folders that benchmarks/gpu/bench.sh carries to the device, in one command (run here, not there):
# ../shared/tools/gpu-wheels.sh's wheels, plus what the comparison's summary imports and the device image
# lacks or holds at a version arch cannot import with (rliable 1.2.0, an sdist built to a wheel; arch 7.2.0;
# pandas 2.3.3 with pytz and tzdata, which the image's pandas 3 no longer needs: a call of 2026-12-24 stopped on
# `No module named 'pytz'`), less what neither `import mujoco` nor mjx loads (mujoco-studio, its wasm, pyopengl) and what the image has at a
# version our pins accept (tensorstore), so the
# carry stays under its 64 MiB. statsmodels and patsy, which `import arch.bootstrap` loads, and matplotlib are
# in the device image (the device library's KINDS.md lists its packages, read 2026-11-17), so they stay out.
# Usage: bash benchmarks/gpu/wheels.sh
set -eu
cd "$(dirname "$0")/../.."
bash ../shared/tools/gpu-wheels.sh
py312=(--no-deps --only-binary=:all: --python-version 3.12 --implementation cp --platform manylinux_2_28_x86_64
       --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 -d .whl)
python3 -m pip download -q "${py312[@]}" arch==7.2.0 pandas==2.3.3 pytz==2026.6 tzdata==2026.6
python3 -m pip wheel -q --no-deps -w .whl rliable==1.2.0  # pure Python: one wheel serves 3.12
rm -f .whl/mujoco_studio-*.whl .whl/mujoco_studio_wasm-*.whl .whl/PyOpenGL-*.whl .whl/pyopengl-*.whl
# tensorstore (21 MiB): the image's 0.1.85 meets orbax 0.12.13's `tensorstore>=0.1.84`, and with it the tree
# (9 MiB on 2026-12-24, clips and figure folders included) no longer fits beside the wheels.
rm -f .whl/tensorstore-*.whl
# .gl: the GL loaders the device README names (0.4 MiB), so that MuJoCo renders there through EGL (the
# figures' videos); bench.sh unpacks them when the call carries .gl.
grep -qx '/.gl/' .git/info/exclude 2>/dev/null || echo '/.gl/' >> .git/info/exclude
mkdir -p .gl /tmp/amd64/partial
apt=(-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 -oDir::State::Lists=/tmp/amd64)
apt-get "${apt[@]}" update > /dev/null && (cd .gl && apt-get "${apt[@]}" download -q libvulkan1 libegl1 libglvnd0 \
  libopengl0 libgl1 libglx0 libgles2 2>&1 | grep -v unsandboxed) || echo "note: no .gl (apt-get failed): the device renders no videos"
# the working tree travels too (tracked and untracked-not-ignored files); one du, so one total line
size=$(( $( (printf '.whl\0.gl\0'; git ls-files -z --cached --others --exclude-standard) | du -cb --files0-from=- | tail -1 | cut -f1) >> 20 ))
ls .whl
echo ".whl + .gl + the working tree: ${size} MiB (a call carries 64 MiB in all): carry both"
[ "$size" -lt 64 ] || { echo "error: .whl + .gl + the tree are ${size} MiB, over the carry's 64 MiB; drop a wheel the run does not import" >&2; exit 1; }
