# The run's config for `dvc repro` (the tiny CPU profile). Every stage reads its section with
# `genima <command> --config params.yaml`; keys left out take the defaults (`genima config show <command>`).
# Experiments: `dvc exp run -S render.K=10`; the paper's findings: pipelines/results/ (docs/reference/pipeline.md).
# The paper's settings: merge configs/paper.yaml (see docs/reference/configuration.md).
profile: tiny

collect:
  tasks: [open_drawer, push_button]
  episodes_per_task: 15
  seed: 0
  workers: 2
  out_dir: outputs/demos/train
  sim:
    image_size: 128

collect_val:
  tasks: ${collect.tasks}
  episodes_per_task: 2
  split: val
  seed: 500000
  workers: 2
  out_dir: outputs/demos/val
  sim:
    image_size: ${collect.sim.image_size}

render:
  demos: outputs/demos/train
  out_dir: outputs/targets
  K: 20
  view_size: 64
  tiled: true
  variants: [diffusion, controller, controller_rgb]  # what the stages below read (add susie, controller_full_context)
  spheres:
    stripes: true

render_val:
  demos: outputs/demos/val
  out_dir: outputs/targets_val
  K: ${render.K}
  view_size: ${render.view_size}
  tiled: ${render.tiled}
  variants: [diffusion]
  spheres:
    stripes: ${render.spheres.stripes}

train_diffusion:
  data: outputs/targets
  out_dir: outputs/checkpoints/diffusion
  diffusion:
    backend: pixel
    pixel:
      unshuffle: 4  # 3.6x cheaper steps than 2 on a CPU (docs/results.md, "Target accuracy")
      last_timestep_fraction: 0.5  # half of each batch where the 1-step sample starts (docs/results.md, round 4)
  validation:
    max_frames: 16
  trainer:
    max_steps: 600
    batch_size: 16
    checkpoint_every_n_steps: 200
    val_every_n_steps: 600

train_controller:
  data: outputs/targets
  out_dir: outputs/checkpoints/controller
  controller:
    backend: act
    inputs: genima
    chunk_size: ${render.K}
    # No wrist view: the 1-step pixel model draws it as a smear, and a controller that relies on it fails on
    # drawn targets (docs/results.md, round 4; paper: all four views).
    views: [front, right_shoulder, left_shoulder]
    act:
      keypoint_tokens: true
      keypoint_layer: layer2
    optim:
      lr_schedule: cosine
      warmup_steps: 100
  trainer:
    max_steps: 2000
    batch_size: 16
    checkpoint_every_n_steps: 500
    val_every_n_steps: 1000

# The paper's ACT baseline (raw RGB in): a short run, to show the column, not to compete.
train_act_baseline:
  data: outputs/targets
  out_dir: outputs/checkpoints/act_baseline
  controller:
    backend: act
    inputs: rgb
    chunk_size: ${render.K}
  trainer:
    max_steps: 300
    batch_size: 16
    checkpoint_every_n_steps: 300
    val_every_n_steps: 300

eval:
  tasks: ${collect.tasks}
  episodes: 8
  seed: 1000000
  workers: 2
  execution_horizon: ${render.K}
  diffusion_checkpoint: outputs/checkpoints/diffusion
  controller_checkpoint: outputs/checkpoints/controller
  train_demos: outputs/demos/train
  sim:
    image_size: ${collect.sim.image_size}

eval_targets:
  data: outputs/targets_val
  checkpoint: outputs/checkpoints/diffusion
  out_dir: outputs/eval_targets
  episodes: all  # targets_val is a separately collected held-out set

report:
  results: [outputs/eval]
  out_dir: outputs/report
