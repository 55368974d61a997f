#!/usr/bin/env bash
# The environment of the LeRobot interoperability test: lerobot needs Python >= 3.12 and a torch older than
# genima's, so it lives in a virtual environment of its own (.venv-lerobot), beside genima's .venv.
# The test (tests/data/test_lerobot_format.py) runs lerobot in it as a subprocess; without it the test is
# skipped and says why. Idempotent. Usage: scripts/lerobot_env.sh   (PYTHON312=/path/to/python3.12 to choose)
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${GENIMA_LEROBOT_VENV:-.venv-lerobot}"
LEROBOT="${GENIMA_LEROBOT_VERSION:-0.6.1}"
EXTRAS="dataset"  # LeRobotDataset (datasets, pyarrow); the policies need nothing more
say() { printf 'lerobot_env: %s\n' "$*" >&2; }

runs312() { "$1" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 12))' >/dev/null 2>&1; }
find_python312() {
  [[ -n "${PYTHON312:-}" ]] && { echo "$PYTHON312"; return; }
  # a pyenv shim exists for versions that are installed but not active, so every candidate is tried
  for p in "$HOME"/.pyenv/versions/3.12*/bin/python3.12 "$(command -v python3.12 2>/dev/null)" \
           /usr/local/bin/python3.12 /usr/bin/python3.12; do
    [[ -n "$p" && -x "$p" ]] && runs312 "$p" && { echo "$p"; return; }
  done
}
PY="$(find_python312 || true)"
if [[ -z "$PY" ]]; then
  say "no Python 3.12 found (set PYTHON312=/path/to/python3.12); the LeRobot test will be skipped"
  exit 3
fi
STAMP="$VENV/.lerobot-$LEROBOT-$EXTRAS"
if [[ ! -f "$STAMP" ]]; then
  [[ -x "$VENV/bin/python" ]] || { say "creating $VENV with $PY"; "$PY" -m venv "$VENV"; }
  say "installing lerobot==$LEROBOT into $VENV (first time: several minutes, several GB)"
  "$VENV/bin/python" -m pip install -q --no-cache-dir --upgrade pip >/dev/null
  "$VENV/bin/python" -m pip install -q --no-cache-dir "lerobot[$EXTRAS]==$LEROBOT"
  touch "$STAMP"
fi
"$VENV/bin/python" -c 'import lerobot, torch; print(f"lerobot_env: ready: lerobot {lerobot.__version__}, torch {torch.__version__}")'
