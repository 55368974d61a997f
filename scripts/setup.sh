#!/usr/bin/env bash
# Set up everything genima needs on a fresh machine: system GL libraries for headless rendering (EGL), a
# virtual environment in .venv with torch/torchvision and the package (+ dev tools with --dev).
# Idempotent: a second run only checks. Usage: scripts/setup.sh [--dev]
set -euo pipefail
cd "$(dirname "$0")/.."
DEV=0
[[ "${1:-}" == "--dev" ]] && DEV=1
PY="${PYTHON:-python3}"
VENV="${GENIMA_VENV:-.venv}"

say() { printf 'setup: %s\n' "$*" >&2; }

# 1. System libraries for MuJoCo and pyrender offscreen rendering (Mesa EGL, software rasteriser).
GL_PKGS="libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libgbm1"
have_gl() { ldconfig -p 2>/dev/null | grep -q 'libEGL.so.1' && ldconfig -p 2>/dev/null | grep -q 'libGL.so.1' \
  && { ls /usr/lib/*/dri/swrast_dri.so /usr/lib/*/dri/*_dri.so >/dev/null 2>&1 || ls /usr/lib/dri/*.so >/dev/null 2>&1; }; }
if ! have_gl; then
  if command -v apt-get >/dev/null 2>&1; then
    SUDO=""
    [[ "$(id -u)" != 0 ]] && command -v sudo >/dev/null 2>&1 && SUDO="sudo"
    say "installing system GL libraries: $GL_PKGS"
    if ! { $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $GL_PKGS >/dev/null; }; then
      say "ERROR: could not install $GL_PKGS (need root or sudo)."
      say "       Install them yourself (Debian/Ubuntu: sudo apt-get install $GL_PKGS), then rerun."
      exit 1
    fi
  else
    say "ERROR: headless rendering needs EGL + Mesa (libEGL.so.1, libGL.so.1, a DRI driver) and no apt-get was found."
    say "       Install your distribution's Mesa EGL packages (Fedora: mesa-libEGL mesa-dri-drivers), then rerun."
    exit 1
  fi
fi

# 2. Python >= 3.10 and the virtual environment.
if ! "$PY" -c 'import sys; sys.exit(sys.version_info < (3, 10))' 2>/dev/null; then
  say "ERROR: genima needs Python >= 3.10 (found: $("$PY" --version 2>&1)); set PYTHON=/path/to/python3.11"
  exit 1
fi
[[ -x "$VENV/bin/python" ]] || { say "creating $VENV"; "$PY" -m venv "$VENV"; }
PIP="$VENV/bin/python -m pip"

# 3. The package (torch/torchvision pins are in pyproject.toml; pip takes them from local wheels when present).
EXTRA=""
[[ $DEV == 1 ]] && EXTRA="[dev]"
STAMP="$VENV/.genima-installed$EXTRA"
HASH="$(cat pyproject.toml | sha256sum | cut -c1-16)"
# torch's CUDA build and its nvidia-* wheels make the environment ~7.2 GB (measured on x86_64); refuse early,
# with the numbers, rather than fail half-installed with pip's "No space left on device".
NEED_GB="${GENIMA_SETUP_NEED_GB:-8}"
if [[ ! -f "$STAMP" || "$(cat "$STAMP")" != "$HASH" ]]; then
  FREE_KB="$(df -Pk "$VENV" | awk 'NR==2 {print $4}')"
  HAVE_KB="$(du -sk "$VENV" 2>/dev/null | cut -f1)"  # an update reinstalls over what is there
  if [[ -n "$FREE_KB" && $((FREE_KB + ${HAVE_KB:-0})) -lt $((NEED_GB * 1024 * 1024)) ]]; then
    say "ERROR: installing into $VENV needs about $NEED_GB GB; $(df -Ph "$VENV" | awk 'NR==2 {print $6 " has " $4}') free."
    say "       Free some space, or put the environment elsewhere: GENIMA_VENV=/path/with/space scripts/setup.sh"
    exit 1
  fi
  say "installing genima$EXTRA into $VENV (first time: several minutes, ~7 GB)"
  $PIP install -q --no-cache-dir --upgrade pip >/dev/null
  $PIP install -q --no-cache-dir -e ".$EXTRA"
  $PIP check
  echo "$HASH" > "$STAMP"
fi

# 4. Smoke check: imports and headless GL.
MUJOCO_GL=egl PYOPENGL_PLATFORM=egl "$VENV/bin/python" - <<'PYEOF'
import sys
try:
    import mujoco
    ctx = mujoco.GLContext(64, 64)
    ctx.make_current()
    ctx.free()
except Exception as exc:  # noqa: BLE001
    sys.exit(f"setup: ERROR: headless EGL rendering does not work ({exc}); install libegl1 libgl1-mesa-dri")
PYEOF
say "ready: $VENV/bin/genima"
