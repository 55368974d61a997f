#!/usr/bin/env bash
# Demonstrations and their renders for the closed-loop measurements (docs/results.md, rounds 5-7):
#   pipelines/closed_loop/data.sh [EPISODES_PER_TASK]      # default 100 (~16 min: collect 13.5, render 2.4, 2 cores)
source "$(dirname "$0")/common.sh"
"$GENIMA" collect "tasks=$TASKS" episodes_per_task="${1:-100}" out_dir="$DEMOS" workers=2
"$GENIMA" render demos="$DEMOS" out_dir="$DATA" 'variants=[diffusion,controller]' view_size=64 workers=2
