# genima for GPU machines: CUDA runtime, headless EGL rendering for MuJoCo and pyrender, the package installed.
#   docker build -t genima .
#   docker run --gpus all -e NVIDIA_DRIVER_CAPABILITIES=all -v "$PWD/outputs:/genima/outputs" genima
# The default command reproduces the pipeline (`dvc repro`); pass `--config configs/paper.yaml` style runs as
#   docker run --gpus all genima dvc exp run -S 'train_diffusion.diffusion.backend=sd-turbo'
FROM nvidia/cuda:13.0.0-cudnn-runtime-ubuntu24.04

ENV DEBIAN_FRONTEND=noninteractive \
    MUJOCO_GL=egl \
    PYOPENGL_PLATFORM=egl \
    NVIDIA_DRIVER_CAPABILITIES=compute,utility,graphics \
    WANDB_MODE=offline \
    PIP_NO_CACHE_DIR=1

# Python, git (DVC experiments need a repository) and EGL/Mesa (the NVIDIA EGL vendor library comes from the
# container toolkit with the "graphics" capability; Mesa is the CPU fallback). Distribution packages are not
# version-pinned: the CUDA base image tag pins the distribution release.
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
        python3 python3-venv python3-dev git ca-certificates \
        libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libglvnd0 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /genima
# Dependencies first (cached layer), then the source.
COPY pyproject.toml README.md ./
COPY scripts/ scripts/
COPY src/ src/
RUN scripts/setup.sh
COPY . .
RUN git init -q 2>/dev/null || true

ENV PATH="/genima/.venv/bin:${PATH}"
CMD ["dvc", "repro"]
