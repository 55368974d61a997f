#!/usr/bin/env bash
# One closed-loop evaluation: 20 episodes per task on seeds 1,000,000-1,000,019, 2 workers (~4-5 min for 60
# episodes of the oracle or Genima; checkpoints=3 three times that).
#   pipelines/closed_loop/eval.sh AGENT CONTROLLER NAME [overrides...]   (e.g. diffusion_checkpoint=...)
source "$(dirname "$0")/common.sh"
AGENT="$1"; CONTROLLER="$2"; NAME="$3"; shift 3
"$GENIMA" eval --config params.yaml agent="$AGENT" "tasks=$TASKS" episodes="${EPISODES:-20}" workers=2 \
    train_demos="$DEMOS" controller_checkpoint="$CONTROLLER" out_dir="$ROOT/eval/$NAME" "$@"
