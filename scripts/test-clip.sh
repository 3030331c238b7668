#!/usr/bin/env bash
# The clip text encoder's tests against the real open_clip, in an environment of their own.
#
# open_clip imports torchvision, and PyPI has no torchvision that imports beside the CPU
# build of torch 2.13.0 the main set-up installs ('operator torchvision::nms does not
# exist': PyPI's torchvision wheels are CUDA builds). This environment pairs
# torch==2.14.1 with torchvision==0.29.1 (a CUDA build that also runs on the CPU; about
# 5.6 GB, 3 minutes on these machines, where pip finds both wheels on local disk), adds
# open_clip_torch and sgbench's light dependencies, and runs only the clip tests.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${SGBENCH_CLIP_VENV:-$here/.venv-clip}"
say() { printf '[test-clip] %s\n' "$*"; }
if [ ! -x "$venv/bin/python" ]; then
  say "creating $venv (torch 2.14.1 + torchvision 0.29.1 + open_clip_torch)"
  python3 -m venv "$venv"
fi
pip=("$venv/bin/python" -m pip --disable-pip-version-check -q)
if ! "$venv/bin/python" -c "import open_clip" 2>/dev/null; then
  "${pip[@]}" install "torch==2.14.1" "torchvision==0.29.1" "open_clip_torch>=3.0,<4"
fi
"${pip[@]}" install --no-deps -e "$here"
"${pip[@]}" install "pydantic>=2,<3" "gymnasium>=1.0,<2" "numpy>=1.26,<3" "pytest>=8"
cd "$here"
exec "$venv/bin/python" -m pytest -q -p no:dash tests/test_text_encoders.py -k clip
