#!/usr/bin/env bash
# Set up (with dev tools) and run the whole test suite, slow end-to-end tests included, then lint.
# Pass pytest arguments to narrow it, e.g. scripts/test.sh -m "not slow" tests/data
# Tests run in TEST_WORKERS processes (default 2; 0 runs them in this one), the longest first.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh --dev
# LeRobot's own environment for the LeRobot interoperability test (Python 3.12; without it the test is skipped)
scripts/lerobot_env.sh || { [[ $? == 3 ]] && echo "test: no Python 3.12, so the LeRobot test will be skipped" >&2; } \
  || exit 1
export WANDB_MODE=offline WANDB_SILENT=true HF_HUB_OFFLINE=1 MUJOCO_GL=egl PYOPENGL_PLATFORM=egl
VENV="${GENIMA_VENV:-.venv}"
"$VENV/bin/ruff" check src tests
exec "$VENV/bin/python" -m pytest -q --timeout=900 --durations=25 -n "${TEST_WORKERS:-2}" --dist worksteal "$@"
