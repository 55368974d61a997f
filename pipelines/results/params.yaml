# The results profile: the suite and recipes behind docs/results.md's tables (Table 1, Fig. 4, Fig. 5 and the
# scaling on our suite). A whole genima profile, read by every stage of pipelines/results/dvc.yaml with
# `--config pipelines/results/params.yaml`; outputs go under outputs/results/. Run it with
#   genima repro pipeline=pipelines/results/dvc.yaml name=table1   # two stages at a time (docs/results.md)
#   pipelines/results/ablations.sh                                 # Fig. 4: one DVC experiment per ablation
# Recipes: the ones measured best on 2 CPU cores (docs/results.md, "How we got here").
profile: results

collect:
  tasks: [open_drawer, push_button, press_switch]
  episodes_per_task: 100
  seed: 0
  workers: 2
  out_dir: outputs/results/demos/train
  sim:
    image_size: 128

collect_val:
  tasks: ${collect.tasks}
  episodes_per_task: 3
  split: val
  seed: 500000
  workers: 2
  out_dir: outputs/results/demos/val
  sim:
    image_size: ${collect.sim.image_size}

render:
  demos: outputs/results/demos/train
  out_dir: outputs/results/targets
  K: 20
  view_size: 64
  tiled: true
  workers: 2
  variants: [diffusion, susie, controller, controller_full_context, controller_rgb]
  spheres:
    stripes: true

render_val:
  demos: outputs/results/demos/val
  out_dir: outputs/results/targets_val
  K: ${render.K}
  view_size: ${render.view_size}
  tiled: ${render.tiled}
  workers: 2
  variants: [diffusion]
  spheres:
    stripes: ${render.spheres.stripes}

# The 1-step pixel model ("pixel T"): one CPU thread, ~1.2 CPU-s a step (4500 steps: ~92 CPU min; with the
# controller's ~18 the 2-hour CPU budget of a Genima result). Every 250th step is kept: the scaling stages
# score the drawings along the training.
train_diffusion:
  data: outputs/results/targets
  out_dir: outputs/results/checkpoints/diffusion
  diffusion:
    backend: pixel
    pixel:
      unshuffle: 4
      last_timestep_fraction: 0.5
  validation:
    episodes_per_task: 3
    max_frames: 32
  trainer:
    max_steps: 4500
    batch_size: 16
    val_every_n_steps: 500
    checkpoint_every_n_steps: 250
    keep_last_checkpoints: 20
    cpu_threads: 1

# SuSIE's goal-image model: the same model and budget as Genima's, drawing the observation K steps ahead.
train_susie:
  data: outputs/results/targets
  out_dir: outputs/results/checkpoints/susie
  diffusion:
    backend: pixel
    target: susie
    pixel:
      unshuffle: 4
      last_timestep_fraction: 0.5
  validation:
    episodes_per_task: 3
    max_frames: 32
  trainer:
    max_steps: 4500
    batch_size: 16
    val_every_n_steps: 500
    checkpoint_every_n_steps: 250
    keep_last_checkpoints: 20
    cpu_threads: 1

# The controller's training samples drawn by the trained pixel model instead of rendered (`genima draw`; beyond
# the paper): the controller of `eval@genima-drawn` learns to read the blurred spheres it reads at test time.
draw:
  data: outputs/results/targets
  checkpoint: outputs/results/checkpoints/diffusion
  out_dir: outputs/results/targets_drawn
  workers: 2

# ACT on the static views' spheres ("ACT BN"): ~15 CPU min. Genima's controller (`train_drawn`, on the pixel
# model's drawings) also sees the wrist camera's raw view (~18 CPU min); the rendered-sphere controller of the
# paper's recipe and the oracle (`train@controller`) does not (docs/decisions.md, "Raw views beside the drawings").
train_controller:
  data: outputs/results/targets
  out_dir: outputs/results/checkpoints/controller
  controller:
    backend: act
    inputs: genima
    chunk_size: ${render.K}
    views: [front, right_shoulder, left_shoulder]
    raw_views: [wrist]
    act:
      keypoint_tokens: true
      keypoint_layer: layer2
    optim:
      lr_schedule: cosine
      warmup_steps: 100
  trainer:
    max_steps: 3000
    batch_size: 16
    checkpoint_every_n_steps: 250
    val_every_n_steps: 500
    keep_last_checkpoints: 20
    cpu_threads: 1

# The paper's RGB baselines get the controller's recipe and budget, on all four raw views (paper: all four).
train_act_baseline:
  data: outputs/results/targets
  out_dir: outputs/results/checkpoints/act_baseline
  controller:
    backend: act
    inputs: rgb
    chunk_size: ${render.K}
    act:
      keypoint_tokens: true
      keypoint_layer: layer2
    optim:
      lr_schedule: cosine
      warmup_steps: 100
  trainer:
    max_steps: 3000
    batch_size: 16
    checkpoint_every_n_steps: 250
    val_every_n_steps: 500
    keep_last_checkpoints: 20
    cpu_threads: 1

train_dp_baseline:
  data: outputs/results/targets
  out_dir: outputs/results/checkpoints/dp_baseline
  controller:
    backend: diffusion-policy
    inputs: rgb
    chunk_size: 16  # paper appendix: Diffusion Policy predicts 16 actions
    optim:
      lr_schedule: cosine
      warmup_steps: 100
  trainer:
    max_steps: 3000
    batch_size: 16
    checkpoint_every_n_steps: 250
    val_every_n_steps: 500
    keep_last_checkpoints: 20
    cpu_threads: 1

# Table 1's protocol: the same evaluation seeds for every agent, the mean over the newest three checkpoints.
eval:
  tasks: ${collect.tasks}
  episodes: 20
  checkpoints: 3
  seed: 1000000
  workers: 2
  execution_horizon: ${render.K}
  videos: 1
  train_demos: outputs/results/demos/train
  diffusion_checkpoint: outputs/results/checkpoints/diffusion
  controller_checkpoint: outputs/results/checkpoints/controller
  sim:
    image_size: ${collect.sim.image_size}

eval_targets:
  data: outputs/results/targets_val
  checkpoint: outputs/results/checkpoints/diffusion
  out_dir: outputs/results/eval_targets
  episodes: all

report:
  results: [outputs/results/eval]
  out_dir: outputs/results/report
  target_accuracy: [outputs/results/eval_targets]
  scaling: [outputs/results/scaling]
  title: genima results (docs/results.md)
