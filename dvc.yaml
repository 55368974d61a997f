# The Genima pipeline (tiny CPU profile by default). Every stage is the same `genima` command a user runs by
# hand, reading its section of params.yaml. Outputs are `persist: true` so that an interrupted stage resumes
# on the next `dvc repro`: each command skips finished episodes / resumes from its last checkpoint. When a
# parameter changed (e.g. `dvc exp run -S render.K=10`), `--on-stale replace` lets the data stages redo outputs
# made with other settings instead of refusing them; training starts fresh by itself in that case.
# See docs/reference/pipeline.md.
stages:
  collect_train:
    cmd: genima collect --on-stale replace --config params.yaml
    deps:
      - src/genima/sim
    params:
      - collect
    outs:
      - outputs/demos/train:
          persist: true

  collect_val:
    cmd: genima collect --on-stale replace --config params.yaml --section collect_val
    deps:
      - src/genima/sim
    params:
      - collect_val
      - collect.tasks
      - collect.sim
    outs:
      - outputs/demos/val:
          persist: true

  render:
    cmd: genima render --on-stale replace --config params.yaml
    deps:
      - outputs/demos/train
      - src/genima/targets
    params:
      - render
    outs:
      - outputs/targets:
          persist: true

  render_val:
    cmd: genima render --on-stale replace --config params.yaml --section render_val
    deps:
      - outputs/demos/val
      - src/genima/targets
    params:
      - render_val
      - render
    outs:
      - outputs/targets_val:
          persist: true

  train_diffusion:
    cmd: genima train diffusion --config params.yaml
    deps:
      - outputs/targets
      - src/genima/diffusion
      - src/genima/training
    params:
      - train_diffusion
    outs:
      - outputs/checkpoints/diffusion:
          persist: true

  train_controller:
    cmd: genima train controller --config params.yaml
    deps:
      - outputs/targets
      - src/genima/control
      - src/genima/training
    params:
      - train_controller
      - render.K
    outs:
      - outputs/checkpoints/controller:
          persist: true

  # The paper's ACT baseline: the same controller on raw RGB observations.
  train_act_baseline:
    cmd: genima train controller --config params.yaml --section train_act_baseline
    deps:
      - outputs/targets
      - src/genima/control
      - src/genima/training
    params:
      - train_act_baseline
      - render.K
    outs:
      - outputs/checkpoints/act_baseline:
          persist: true

  eval_targets:
    cmd: genima eval targets --config params.yaml
    deps:
      - outputs/targets_val
      - outputs/demos/val
      - outputs/checkpoints/diffusion
      - src/genima/diffusion
    params:
      - eval_targets
    outs:
      - outputs/eval_targets

  eval_expert:
    cmd: genima eval --on-stale replace --config params.yaml agent=expert out_dir=outputs/eval/expert
    deps:
      - src/genima/sim
      - src/genima/evaluate
    params:
      - eval
    outs:
      - outputs/eval/expert:
          persist: true

  eval_oracle:
    cmd: genima eval --on-stale replace --config params.yaml agent=oracle out_dir=outputs/eval/oracle
    deps:
      - outputs/checkpoints/controller
      - src/genima/evaluate
      - src/genima/agents
    params:
      - eval
    outs:
      - outputs/eval/oracle:
          persist: true

  eval_genima:
    cmd: genima eval --on-stale replace --config params.yaml agent=genima out_dir=outputs/eval/genima
    deps:
      - outputs/checkpoints/diffusion
      - outputs/checkpoints/controller
      - src/genima/evaluate
      - src/genima/agents
    params:
      - eval
    outs:
      - outputs/eval/genima:
          persist: true

  eval_act_baseline:
    cmd: >-
      genima eval --on-stale replace --config params.yaml agent=act controller_checkpoint=outputs/checkpoints/act_baseline
      out_dir=outputs/eval/act_baseline
    deps:
      - outputs/checkpoints/act_baseline
      - src/genima/evaluate
      - src/genima/agents
    params:
      - eval
    outs:
      - outputs/eval/act_baseline:
          persist: true

  report:
    cmd: genima report --config params.yaml metrics_file=metrics.json
    deps:
      - outputs/eval/expert
      - outputs/eval/oracle
      - outputs/eval/genima
      - outputs/eval/act_baseline
      - outputs/eval_targets
      - src/genima/report
    params:
      - report
    outs:
      - outputs/report
    metrics:
      # git-tracked (committed: a known-good run of the tiny profile), so `dvc metrics diff` compares with it
      - metrics.json:
          cache: false

metrics:
  - outputs/checkpoints/diffusion/metrics.json
  - outputs/checkpoints/controller/metrics.json
  - outputs/eval_targets/target_accuracy.json

# Plots named by id with their files under y: DVC then reads the files only when it draws them. A plot keyed by its
# file would make `dvc exp save` list the directory output holding it, which fails on a clone whose cache lacks it.
plots:
  - success_by_task:
      x: task
      y: {outputs/report/plots/success_by_task.json: success}
      template: bar_horizontal
  - controller_loss:
      x: step
      y: {outputs/checkpoints/controller/logs/metrics.csv: train/loss}
  - diffusion_loss:
      x: step
      y: {outputs/checkpoints/diffusion/logs/metrics.csv: train/loss}
