#!/usr/bin/env bash
# The ACT controller of rounds 5-7 ("ACT BN": params.yaml's tiny recipe, static views, 3000 steps, ~18 CPU min).
#   pipelines/closed_loop/train_controller.sh NAME [STEPS] [overrides...]
source "$(dirname "$0")/common.sh"
NAME="$1"; STEPS="${2:-3000}"; shift; [[ $# -gt 0 ]] && shift
"$GENIMA" train controller --config params.yaml data="$DATA" out_dir="$ROOT/$NAME" trainer.max_steps="$STEPS" \
    trainer.checkpoint_every_n_steps=250 trainer.val_every_n_steps=500 trainer.cpu_threads=1 \
    trainer.keep_last_checkpoints=20 "$@"
