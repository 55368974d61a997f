#!/usr/bin/env bash
# One command from a fresh clone to a report: set up, then run the tiny CPU pipeline
# (collect -> render -> train diffusion + controller -> eval -> report). A second run reuses finished work.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export WANDB_MODE="${WANDB_MODE:-offline}"
exec "${GENIMA_VENV:-.venv}/bin/genima" quickstart "$@"
