# Shared settings of the closed-loop measurements in docs/results.md (sourced by the scripts beside it).
#   ROOT   where data, checkpoints and evaluations go (default outputs/closed_loop)
#   DEMOS  the demonstrations (default $ROOT/demos);  DATA  their renders (default $ROOT/targets)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
ROOT="${ROOT:-outputs/closed_loop}"
DEMOS="${DEMOS:-$ROOT/demos}"
DATA="${DATA:-$ROOT/targets}"
TASKS="${TASKS:-[open_drawer,push_button,press_switch]}"
GENIMA="${GENIMA_VENV:-.venv}/bin/genima"
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}" WANDB_MODE="${WANDB_MODE:-offline}"
