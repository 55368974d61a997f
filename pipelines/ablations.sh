#!/usr/bin/env bash
# Queue the paper's Fig. 4 ablations as DVC experiments (each a -S override of params.yaml), then run them.
#   pipelines/ablations.sh [JOBS]      # JOBS experiments in parallel (default 1)
#   dvc exp show --only-changed        # compare them; `genima report` adds the ablation plot
# Each experiment reruns only the stages its parameter reaches (e.g. eval.execution_horizon: eval + report).
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS="${1:-1}"
queue() { local name="$1"; shift; dvc exp run --queue --name "$name" "$@"; }

queue chunk-10            -S render.K=10
queue chunk-30            -S render.K=30
queue horizon-10          -S eval.execution_horizon=10
queue horizon-5           -S eval.execution_horizon=5
queue untiled             -S render.tiled=false
queue no-stripes          -S render.spheres.stripes=false
queue full-context        -S train_controller.controller.inputs=full_context
queue diffusion-policy    -S train_controller.controller.backend=diffusion-policy
queue sdxl-turbo          -S train_diffusion.diffusion.backend=sdxl-turbo
queue diffusion-steps-1   -S eval.diffusion_steps=1
queue diffusion-steps-5   -S eval.diffusion_steps=5
queue diffusion-steps-10  -S eval.diffusion_steps=10
queue demos-5             -S render.episodes_per_task=5
queue demos-10            -S render.episodes_per_task=10

dvc queue start --jobs "$JOBS"
echo "queued; follow with: dvc queue status; dvc exp show --only-changed"
