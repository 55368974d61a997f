#!/usr/bin/env bash
# Multi-node, multi-GPU training on SLURM with Lightning's SLURM environment (one task per GPU).
#   sbatch pipelines/slurm_train.sbatch diffusion --config configs/paper.yaml
#SBATCH --job-name=genima-train
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=4
#SBATCH --gpus-per-node=4
#SBATCH --cpus-per-task=8
#SBATCH --time=24:00:00
set -euo pipefail
STAGE="${1:?usage: sbatch pipelines/slurm_train.sbatch diffusion|controller [genima args...]}"
shift
export WANDB_MODE="${WANDB_MODE:-offline}" MUJOCO_GL=egl PYOPENGL_PLATFORM=egl
srun .venv/bin/genima train "$STAGE" "$@" \
  trainer.accelerator=gpu trainer.strategy=ddp trainer.precision=bf16-mixed \
  trainer.devices="$SLURM_NTASKS_PER_NODE" trainer.num_nodes="$SLURM_NNODES"
