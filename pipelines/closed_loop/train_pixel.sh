#!/usr/bin/env bash
# The 1-step pixel diffusion model of rounds 4-7 ("pixel T"): one CPU thread, ~37 min for 1750 steps.
#   pipelines/closed_loop/train_pixel.sh NAME [STEPS] [overrides...]
source "$(dirname "$0")/common.sh"
NAME="$1"; STEPS="${2:-1750}"; shift; [[ $# -gt 0 ]] && shift
"$GENIMA" train diffusion data="$DATA" out_dir="$ROOT/$NAME" diffusion.backend=pixel \
    diffusion.pixel.unshuffle=4 diffusion.pixel.last_timestep_fraction=0.5 trainer.max_steps="$STEPS" \
    trainer.batch_size=16 trainer.val_every_n_steps=250 trainer.checkpoint_every_n_steps=125 \
    trainer.keep_last_checkpoints=16 trainer.cpu_threads=1 validation.episodes_per_task=3 validation.max_frames=32 "$@"
