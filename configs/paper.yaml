# The paper's settings (Genima, CoRL 2024, appendix). Merge over the defaults with `--config configs/paper.yaml`.
# Each section is owned by the stage that reads it; see README "Configuration".
profile: paper
collect:
  episodes_per_task: 50
  sim:
    image_size: 256
render:
  K: 20
  view_size: 256
eval:
  episodes: 25
  sim:
    image_size: 256
