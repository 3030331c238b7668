#!/usr/bin/env bash
# One idempotent set-up for sgbench on a fresh Debian/Ubuntu machine.
#
# Does, each step only where it is missing:
#   1. system packages: libusb-1.0-0 (open3d imports it), python3-venv where the
#      interpreter lacks ensurepip, chromium and chromium-driver (the test of the
#      static leaderboard page opens it in headless Chromium; SGBENCH_NO_BROWSER=1 skips them);
#   2. a virtual environment in .venv (override with SGBENCH_VENV);
#   3. PyTorch: a CPU build on a machine without an NVIDIA driver (an unpinned
#      `torch` would pull a multi-GB CUDA build);
#   4. sgbench itself, editable (with its test extras unless SGBENCH_SETUP=run: `make demo`
#      needs no test tools and no browser);
#   5. a Vulkan device for SAPIEN's renderer: where none is usable, a recent Mesa
#      lavapipe (software Vulkan on the CPU). Debian 12's own Mesa (22.3) is too old
#      for SAPIEN 3, so on bookworm it comes from bookworm-backports (Mesa >= 24.3).
#
# Packages are installed with uv (itself installed from the package index first: it resolves and
# installs in parallel, about 1 minute for everything against about 3 with pip), or with pip where
# uv cannot be had or fails. Safe to run again: a second run checks and installs nothing.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${SGBENCH_VENV:-$here/.venv}"
python="${PYTHON:-python3}"
torch_version="2.13.0"
purpose="${SGBENCH_SETUP:-test}"  # test: everything; run: what `make demo` and the CLI need
case "$purpose" in test|run) ;; *) printf '[setup] error: SGBENCH_SETUP=%s: use test or run\n' "$purpose" >&2; exit 2;; esac
if [ "$purpose" = run ]; then SGBENCH_NO_BROWSER=1; fi
say() { printf '[setup] %s\n' "$*"; }

sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then sudo_cmd=(sudo); fi
apt_updated=0
apt_install() {  # apt_install REASON PKG... [-t SUITE]
  local reason="$1"; shift
  say "installing system packages: $* ($reason)"
  if [ "$apt_updated" -eq 0 ]; then
    "${sudo_cmd[@]}" apt-get update -qq
    apt_updated=1
  fi
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq "$@" >/dev/null
}
have_deb() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }

# 1. system packages ---------------------------------------------------------
if command -v dpkg-query >/dev/null; then
  have_deb libusb-1.0-0 || apt_install "open3d needs libusb-1.0.so.0 to import" libusb-1.0-0
  if ! "$python" -c "import ensurepip, venv" 2>/dev/null; then
    pyver="$("$python" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')"
    apt_install "the interpreter has no venv/ensurepip" "python${pyver}-venv"
  fi
  if [ "${SGBENCH_NO_BROWSER:-0}" != 1 ] && ! { have_deb chromium && have_deb chromium-driver; }; then
    apt_install "tests/test_board_page.py opens the leaderboard page in headless Chromium" chromium chromium-driver \
      || say "no Debian chromium/chromium-driver here: the browser test of tests/test_board_page.py will skip"
  fi
fi

# 2. virtual environment -----------------------------------------------------
if [ ! -x "$venv/bin/python" ]; then
  say "creating the virtual environment $venv"
  "$python" -m venv "$venv"
fi
pip=("$venv/bin/python" -m pip --disable-pip-version-check -q)
if [ ! -x "$venv/bin/uv" ] && [ "${SGBENCH_NO_UV:-0}" != 1 ]; then
  "${pip[@]}" install uv >/dev/null 2>&1 || say "uv is not available from the package index: installing with pip"
fi
uv=()  # uv pip install with pip's find-links, where uv is there and wanted
if [ -x "$venv/bin/uv" ] && [ "${SGBENCH_NO_UV:-0}" != 1 ]; then
  uv=("$venv/bin/uv" pip install --python "$venv/bin/python")
  if [ -n "${PIP_FIND_LINKS:-}" ]; then uv+=(--find-links "$PIP_FIND_LINKS"); fi
fi
install() {  # install ARGS...: uv where it works, pip otherwise
  if [ "${#uv[@]}" -gt 0 ]; then
    "${uv[@]}" -q --compile-bytecode "$@" && return 0
    say "uv failed; trying pip"
  fi
  "${pip[@]}" install "$@"
}
offers_cpu_torch() {  # does the default index (or find-links) offer a +cpu build of torch?
  if [ "${#uv[@]}" -gt 0 ]; then
    "${uv[@]}" --dry-run "torch==$torch_version" 2>&1 | grep -q '+cpu'
  else
    "${pip[@]}" install --dry-run --no-deps --report - "torch==$torch_version" 2>/dev/null | grep -q '+cpu'
  fi
}

# 3. PyTorch -------------------------------------------------------------------
if ! "$venv/bin/python" -c "import torch" 2>/dev/null; then
  if command -v nvidia-smi >/dev/null && nvidia-smi -L >/dev/null 2>&1; then
    say "installing torch==$torch_version (NVIDIA driver found: default CUDA build)"
    install "torch==$torch_version"
  elif offers_cpu_torch; then
    say "installing torch==$torch_version, CPU build (no NVIDIA driver; the default index offers one)"
    install "torch==$torch_version"
  else
    say "installing torch==$torch_version, CPU build from PyTorch's CPU index (no NVIDIA driver)"
    install "torch==$torch_version" --extra-index-url https://download.pytorch.org/whl/cpu
  fi
fi

# 4. sgbench and its dependencies --------------------------------------------
stamp="$venv/.sgbench-installed-$purpose"
fresh() { [ -f "$1" ] && ! [ "$here/pyproject.toml" -nt "$1" ]; }  # installed since pyproject.toml changed
# the test set-up holds the run set-up's packages too (.sgbench-installed: an older set-up's test stamp)
if ! fresh "$stamp" && ! fresh "$venv/.sgbench-installed-test" && ! fresh "$venv/.sgbench-installed"; then
  if [ "$purpose" = test ]; then target="$here[test]"; note=""; else target="$here"; note=" (no test tools)"; fi
  say "installing sgbench and its dependencies into $venv$note"
  install -e "$target"
  touch "$stamp"
fi

# 4b. the startup hook: tools that gym.make an id they read from a file without importing sgbench
# (ManiSkill's replay_trajectory: the trajectory's env_id has no "sgbench:" module prefix) find the ids
if ! "$venv/bin/python" -m sgbench.tooling hook status 2>/dev/null | grep -q ': installed$'; then
  say "installing the startup hook that registers the sgbench ids wherever gymnasium is imported (sgbench/autoregister.py)"
  "$venv/bin/python" -m sgbench.tooling hook install >/dev/null
fi

# 5. Vulkan for SAPIEN's renderer --------------------------------------------
probe_vulkan() {
  "$venv/bin/python" - <<'PY' >/dev/null 2>&1
import sapien
sapien.Scene()  # raises "failed to find a rendering device" without a usable Vulkan ICD
PY
}
if ! probe_vulkan; then
  say "no usable Vulkan device for SAPIEN: installing Mesa's lavapipe (CPU Vulkan)"
  codename="$(. /etc/os-release && echo "${VERSION_CODENAME:-}")"
  if [ "$codename" = "bookworm" ]; then
    src=/etc/apt/sources.list.d/sgbench-backports.sources
    if ! grep -rqs "bookworm-backports" /etc/apt/sources.list /etc/apt/sources.list.d/; then
      mirror="$(awk '/^URIs:/{print $2; exit}' /etc/apt/sources.list.d/debian.sources 2>/dev/null || true)"
      mirror="${mirror:-http://deb.debian.org/debian}"
      say "adding the bookworm-backports suite ($mirror) for Mesa >= 24.3: $src"
      printf 'Types: deb\nURIs: %s\nSuites: bookworm-backports\nComponents: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n' \
        "$mirror" | "${sudo_cmd[@]}" tee "$src" >/dev/null
      apt_updated=0
    fi
    apt_install "SAPIEN 3 needs Mesa >= 24.3 lavapipe" -t bookworm-backports mesa-vulkan-drivers libvulkan1
  else
    apt_install "software Vulkan for SAPIEN" mesa-vulkan-drivers libvulkan1
  fi
  if ! probe_vulkan; then
    say "ERROR: SAPIEN still finds no rendering device. It needs a Vulkan driver:"
    say "  an NVIDIA driver, or Mesa >= 24.3 (lavapipe). Check with: vulkaninfo --summary"
    exit 1
  fi
fi
say "ready: $venv ($("$venv/bin/python" -c 'import torch, sapien, mani_skill; print(f"torch {torch.__version__}, sapien {sapien.__version__}, mani_skill {mani_skill.__version__}")'))"
