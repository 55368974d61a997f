# The results pipeline: every number of docs/results.md's main tables, made from nothing on a clean checkout.
# Each stage is the `genima` command a user runs by hand, reading its section of pipelines/results/params.yaml
# (the results profile), run from the repository root; outputs go under outputs/results/ and resume after an
# interruption (persist: true; every command skips finished episodes and resumes from its last checkpoint).
#   genima repro pipeline=pipelines/results/dvc.yaml name=table1   Table 1 (paper layout), Fig. 5, the scaling
#                                                                  and Fig. 6, two stages at a time, recorded as
#                                                                  experiment table1 (`dvc exp run` works too,
#                                                                  one stage at a time)
#   pipelines/results/ablations.sh                       Fig. 4: one named experiment per ablation
#   dvc exp show                                         every experiment with its params and metrics
vars:
  - P: pipelines/results/params.yaml
  - O: --on-stale replace --config pipelines/results/params.yaml
  - fig5_episodes: 10
  # the pixel model's checkpoints the scaling stages score (kept: every 250th step of train_diffusion)
  - scaling_targets: [step-001000, step-001750, step-002500, step-003500, step-004500]
  - scaling_genima: [step-001750, step-003000]
  # the pixel model's checkpoints that draw the training observations for a controller of their own (scaling of
  # the results profile's Genima, whose controller reads its pixel model's drawings)
  - scaling_drawn: [step-001750, step-003000]
  # the pixel model's steps at the whole 2-CPU-hour budget of a Genima result (with the controller's 3000)
  - full_budget_steps: 6800

stages:
  collect_train:
    wdir: ../..
    cmd: genima collect ${O}
    deps: [src/genima/sim]
    params:
      - ${P}: [collect]
    outs:
      - outputs/results/demos/train: {persist: true}

  collect_val:
    wdir: ../..
    cmd: genima collect --section collect_val ${O}
    deps: [src/genima/sim]
    params:
      - ${P}: [collect_val, collect.tasks, collect.sim]
    outs:
      - outputs/results/demos/val: {persist: true}

  render:
    wdir: ../..
    cmd: genima render ${O}
    deps: [outputs/results/demos/train, src/genima/targets]
    params:
      - ${P}: [render]
    outs:
      - outputs/results/targets: {persist: true}

  render_val:
    wdir: ../..
    cmd: genima render --section render_val ${O}
    deps: [outputs/results/demos/val, src/genima/targets]
    params:
      - ${P}: [render_val, render]
    outs:
      - outputs/results/targets_val: {persist: true}

  train:
    foreach:
      # overrides: after the section, each with its leading space
      diffusion: {section: train_diffusion, command: diffusion, code: src/genima/diffusion, overrides: ""}
      susie: {section: train_susie, command: diffusion, code: src/genima/diffusion, overrides: ""}
      # the paper's recipe: spheres only, no raw view beside them (train_drawn's controller has them)
      controller: {section: train_controller, command: controller, code: src/genima/control,
                   overrides: " controller.raw_views=[]"}
      act_baseline: {section: train_act_baseline, command: controller, code: src/genima/control, overrides: ""}
      dp_baseline: {section: train_dp_baseline, command: controller, code: src/genima/control, overrides: ""}
    do:
      wdir: ../..
      cmd: genima train ${item.command} --config ${P} --section ${item.section}${item.overrides}
      deps: [outputs/results/targets, "${item.code}", src/genima/training]
      params:
        - ${P}: ["${item.section}", render.K]
      outs:
        - outputs/results/checkpoints/${key}: {persist: true}

  # The controller on the pixel model's own drawings of its training data (beyond the paper): the same recipe as
  # train@controller, on what Genima's controller reads at test time.
  draw:
    wdir: ../..
    cmd: genima draw ${O}
    deps: [outputs/results/targets, outputs/results/checkpoints/diffusion, src/genima/diffusion]
    params:
      - ${P}: [draw]
    outs:
      - outputs/results/targets_drawn: {persist: true}

  train_drawn:
    wdir: ../..
    cmd: >-
      genima train controller --config ${P} --section train_controller data=outputs/results/targets_drawn
      raw_data=outputs/results/targets out_dir=outputs/results/checkpoints/controller_drawn
    deps: [outputs/results/targets_drawn, outputs/results/targets/controller_rgb, src/genima/control,
           src/genima/training]
    params:
      - ${P}: [train_controller, render.K]
    outs:
      - outputs/results/checkpoints/controller_drawn: {persist: true}

  eval_targets:
    wdir: ../..
    cmd: genima eval targets --config ${P}
    deps: [outputs/results/targets_val, outputs/results/demos/val, outputs/results/checkpoints/diffusion,
           src/genima/diffusion]
    params:
      - ${P}: [eval_targets]
    outs:
      - outputs/results/eval_targets

  # The controllers open loop, on the episodes their training held out (why a controller fails: not learned, or
  # closed-loop drift).
  eval_actions:
    foreach: [controller, act_baseline, dp_baseline]
    do:
      wdir: ../..
      cmd: >-
        genima eval actions checkpoint=outputs/results/checkpoints/${item}
        out_dir=outputs/results/eval_actions/${item}
      deps: ["outputs/results/checkpoints/${item}", outputs/results/targets, src/genima/control]
      outs:
        - outputs/results/eval_actions/${item}

  # Table 1: every agent on the same evaluation seeds, the mean over the newest three checkpoints.
  eval:
    foreach:
      expert: {agent: expert, controller: outputs/results/demos/train, diffusion: outputs/results/demos/train}
      oracle: {agent: oracle, controller: outputs/results/checkpoints/controller,
               diffusion: outputs/results/demos/train}
      # Genima: the controller trained on the pixel model's own drawings (beyond the paper; docs/decisions.md,
      # "Controller on drawn targets"); genima-rendered: the paper's recipe, the controller on rendered spheres.
      genima: {agent: genima, controller: outputs/results/checkpoints/controller_drawn,
               diffusion: outputs/results/checkpoints/diffusion}
      genima-rendered: {agent: genima, controller: outputs/results/checkpoints/controller,
                        diffusion: outputs/results/checkpoints/diffusion}
      geometric: {agent: geometric, controller: outputs/results/demos/train,
                  diffusion: outputs/results/checkpoints/diffusion}
      genima-refit: {agent: genima-refit, controller: outputs/results/checkpoints/controller,
                     diffusion: outputs/results/checkpoints/diffusion}
      act: {agent: act, controller: outputs/results/checkpoints/act_baseline,
            diffusion: outputs/results/demos/train}
      diffusion-policy: {agent: diffusion-policy, controller: outputs/results/checkpoints/dp_baseline,
                         diffusion: outputs/results/demos/train}
      susie: {agent: susie, controller: outputs/results/checkpoints/act_baseline,
              diffusion: outputs/results/checkpoints/susie}
    do:
      wdir: ../..
      cmd: >-
        genima eval ${O} agent=${item.agent} controller_checkpoint=${item.controller}
        diffusion_checkpoint=${item.diffusion} out_dir=outputs/results/eval/${key}
      deps: ["${item.controller}", "${item.diffusion}", src/genima/evaluate, src/genima/agents]
      params:
        - ${P}: [eval]
      outs:
        - outputs/results/eval/${key}: {persist: true}

  # Fig. 5: Genima and ACT on RGB under each perturbation category (10 episodes per task and category).
  eval_perturbed_genima:
    foreach: [object_color, distractors, lighting, table_texture, background, camera_pose]
    do:
      wdir: ../..
      cmd: >-
        genima eval ${O} agent=genima 'perturb=[${item}]' episodes=${fig5_episodes} checkpoints=1 videos=0
        controller_checkpoint=outputs/results/checkpoints/controller_drawn out_dir=outputs/results/eval/genima-${item}
      deps: [outputs/results/checkpoints/controller_drawn, outputs/results/checkpoints/diffusion, src/genima/evaluate,
             src/genima/agents]
      params:
        - ${P}: [eval]
      outs:
        - outputs/results/eval/genima-${item}: {persist: true}

  eval_perturbed_act:
    foreach: [object_color, distractors, lighting, table_texture, background, camera_pose]
    do:
      wdir: ../..
      cmd: >-
        genima eval ${O} agent=act 'perturb=[${item}]' episodes=${fig5_episodes} checkpoints=1 videos=0
        controller_checkpoint=outputs/results/checkpoints/act_baseline out_dir=outputs/results/eval/act-${item}
      deps: [outputs/results/checkpoints/act_baseline, src/genima/evaluate, src/genima/agents]
      params:
        - ${P}: [eval]
      outs:
        - outputs/results/eval/act-${item}: {persist: true}

  # Fig. 6: spatial generalization on take_lid_off_saucepan: trained on placements outside a held-out quadrant of
  # the saucepan's range, evaluated inside it (`sim.region`), Genima against ACT on RGB.
  collect_spatial:
    wdir: ../..
    cmd: >-
      genima collect ${O} 'tasks=[take_lid_off_saucepan]' sim.region=train out_dir=outputs/results/spatial/demos
    deps: [src/genima/sim]
    params:
      - ${P}: [collect]
    outs:
      - outputs/results/spatial/demos: {persist: true}

  render_spatial:
    wdir: ../..
    cmd: genima render ${O} demos=outputs/results/spatial/demos out_dir=outputs/results/spatial/targets
    deps: [outputs/results/spatial/demos, src/genima/targets]
    params:
      - ${P}: [render]
    outs:
      - outputs/results/spatial/targets: {persist: true}

  train_spatial:
    foreach:
      # Fig. 6's Genima is the paper's recipe, spheres only (as train@controller); overrides as there
      diffusion: {section: train_diffusion, command: diffusion, code: src/genima/diffusion, overrides: ""}
      controller: {section: train_controller, command: controller, code: src/genima/control,
                   overrides: " controller.raw_views=[]"}
      act_baseline: {section: train_act_baseline, command: controller, code: src/genima/control, overrides: ""}
    do:
      wdir: ../..
      cmd: >-
        genima train ${item.command} --config ${P} --section ${item.section}${item.overrides}
        data=outputs/results/spatial/targets
        out_dir=outputs/results/spatial/checkpoints/${key}
      deps: [outputs/results/spatial/targets, "${item.code}", src/genima/training]
      params:
        - ${P}: ["${item.section}", render.K]
      outs:
        - outputs/results/spatial/checkpoints/${key}: {persist: true}

  eval_spatial:
    foreach:
      genima: {controller: outputs/results/spatial/checkpoints/controller}
      act: {controller: outputs/results/spatial/checkpoints/act_baseline}
    do:
      wdir: ../..
      cmd: >-
        genima eval ${O} agent=${key} 'tasks=[take_lid_off_saucepan]' sim.region=test
        controller_checkpoint=${item.controller} diffusion_checkpoint=outputs/results/spatial/checkpoints/diffusion
        train_demos=outputs/results/spatial/demos 'label=${key} (held-out region)'
        out_dir=outputs/results/eval/spatial-${key}
      deps: ["${item.controller}", outputs/results/spatial/checkpoints/diffusion, src/genima/evaluate,
             src/genima/agents]
      params:
        - ${P}: [eval]
      outs:
        - outputs/results/eval/spatial-${key}: {persist: true}

  # Scaling: the drawings' accuracy (px, and mm after the kinematic fit) and Genima's success against the pixel
  # model's training compute (its checkpoints' CPU minutes, checkpoints/diffusion/cpu_time.json). Each stage
  # depends on the one checkpoint it reads, so a longer training of the pixel model leaves them up to date.
  scaling_targets:
    foreach: ${scaling_targets}
    do:
      wdir: ../..
      cmd: >-
        genima eval targets --config ${P} checkpoint=outputs/results/checkpoints/diffusion/checkpoints/${item}
        out_dir=outputs/results/scaling/targets/${item}
      deps: [outputs/results/targets_val, outputs/results/demos/val,
             "outputs/results/checkpoints/diffusion/checkpoints/${item}", src/genima/diffusion]
      params:
        - ${P}: [eval_targets]
      outs:
        - outputs/results/scaling/targets/${item}

  scaling_genima:
    foreach: ${scaling_genima}
    do:
      wdir: ../..
      cmd: >-
        genima eval ${O} agent=genima checkpoints=1 videos=0
        diffusion_checkpoint=outputs/results/checkpoints/diffusion/checkpoints/${item}
        'label=genima (diffusion ${item})' out_dir=outputs/results/scaling/genima/${item}
      deps: [outputs/results/checkpoints/controller, "outputs/results/checkpoints/diffusion/checkpoints/${item}",
             src/genima/evaluate, src/genima/agents]
      params:
        - ${P}: [eval]
      outs:
        - outputs/results/scaling/genima/${item}: {persist: true}

  # Scaling of the results profile's Genima: the pixel model at an earlier checkpoint draws the training
  # observations, a controller learns on those drawings, and Genima runs with both (the newest controller
  # checkpoint, 60 episodes). Drawings and controllers stay out of outputs/results/scaling, which the report reads.
  scaling_draw:
    foreach: ${scaling_drawn}
    do:
      wdir: ../..
      cmd: >-
        genima draw ${O} checkpoint=outputs/results/checkpoints/diffusion/checkpoints/${item}
        out_dir=outputs/results/scaling_drawn/${item}/targets
      deps: [outputs/results/targets, "outputs/results/checkpoints/diffusion/checkpoints/${item}",
             src/genima/diffusion]
      params:
        - ${P}: [draw]
      outs:
        - outputs/results/scaling_drawn/${item}/targets: {persist: true}

  scaling_train_drawn:
    foreach: ${scaling_drawn}
    do:
      wdir: ../..
      cmd: >-
        genima train controller --config ${P} --section train_controller
        data=outputs/results/scaling_drawn/${item}/targets raw_data=outputs/results/targets
        out_dir=outputs/results/scaling_drawn/${item}/controller
      deps: ["outputs/results/scaling_drawn/${item}/targets", outputs/results/targets/controller_rgb, src/genima/control,
             src/genima/training]
      params:
        - ${P}: [train_controller, render.K]
      outs:
        - outputs/results/scaling_drawn/${item}/controller: {persist: true}

  scaling_genima_drawn:
    foreach: ${scaling_drawn}
    do:
      wdir: ../..
      cmd: >-
        genima eval ${O} agent=genima checkpoints=1 videos=0
        diffusion_checkpoint=outputs/results/checkpoints/diffusion/checkpoints/${item}
        controller_checkpoint=outputs/results/scaling_drawn/${item}/controller
        'label=genima (diffusion ${item}, controller on its drawings)' out_dir=outputs/results/scaling/genima_drawn/${item}
      deps: ["outputs/results/scaling_drawn/${item}/controller",
             "outputs/results/checkpoints/diffusion/checkpoints/${item}", src/genima/evaluate, src/genima/agents]
      params:
        - ${P}: [eval]
      outs:
        - outputs/results/scaling/genima_drawn/${item}: {persist: true}

  # Scaling with view resolution at equal compute: the pixel model drawing 128-px views (unshuffle 8: the same
  # 32 x 32 token grid, the same steps and about the same CPU minutes as the 64-px model's), its drawings
  # downsampled for the same 64-px controller.
  render_128px:
    foreach:
      train: {section: render, demos: outputs/results/demos/train}
      val: {section: render_val, demos: outputs/results/demos/val}
    do:
      wdir: ../..
      cmd: >-
        genima render --section ${item.section} ${O} view_size=128 'variants=[diffusion]'
        out_dir=outputs/results/resolution/targets_${key}
      deps: ["${item.demos}", src/genima/targets]
      params:
        - ${P}: ["${item.section}", render]
      outs:
        - outputs/results/resolution/targets_${key}: {persist: true}

  train_128px:
    wdir: ../..
    cmd: >-
      genima train diffusion --config ${P} --section train_diffusion data=outputs/results/resolution/targets_train
      out_dir=outputs/results/resolution/diffusion diffusion.pixel.unshuffle=8
    deps: [outputs/results/resolution/targets_train, src/genima/diffusion, src/genima/training]
    params:
      - ${P}: [train_diffusion, render.K]
    outs:
      - outputs/results/resolution/diffusion: {persist: true}

  scaling_128px_targets:
    wdir: ../..
    cmd: >-
      genima eval targets --config ${P} data=outputs/results/resolution/targets_val
      checkpoint=outputs/results/resolution/diffusion out_dir=outputs/results/scaling/targets/128px
    deps: [outputs/results/resolution/targets_val, outputs/results/demos/val, outputs/results/resolution/diffusion,
           src/genima/diffusion]
    params:
      - ${P}: [eval_targets]
    outs:
      - outputs/results/scaling/targets/128px

  scaling_128px_genima:
    wdir: ../..
    cmd: >-
      genima eval ${O} agent=genima videos=0 diffusion_checkpoint=outputs/results/resolution/diffusion
      'label=genima (128-px drawings)' out_dir=outputs/results/scaling/genima/128px
    deps: [outputs/results/checkpoints/controller, outputs/results/resolution/diffusion, src/genima/evaluate,
           src/genima/agents]
    params:
      - ${P}: [eval]
    outs:
      - outputs/results/scaling/genima/128px: {persist: true}

  # Scaling to the whole training budget of a Genima result (2 CPU hours with the controller's 16 minutes): the
  # pixel model trained 6800 steps instead of 4500, evaluated like Table 1's (its newest three checkpoints).
  train_full_budget:
    wdir: ../..
    cmd: >-
      genima train diffusion --config ${P} --section train_diffusion trainer.max_steps=${full_budget_steps}
      out_dir=outputs/results/full_budget/diffusion
    deps: [outputs/results/targets, src/genima/diffusion, src/genima/training]
    params:
      - ${P}: [train_diffusion, render.K]
    outs:
      - outputs/results/full_budget/diffusion: {persist: true}

  scaling_full_budget_targets:
    wdir: ../..
    cmd: >-
      genima eval targets --config ${P} checkpoint=outputs/results/full_budget/diffusion
      out_dir=outputs/results/scaling/targets/full_budget
    deps: [outputs/results/targets_val, outputs/results/demos/val, outputs/results/full_budget/diffusion,
           src/genima/diffusion]
    params:
      - ${P}: [eval_targets]
    outs:
      - outputs/results/scaling/targets/full_budget

  scaling_full_budget_genima:
    wdir: ../..
    cmd: >-
      genima eval ${O} agent=genima videos=0 diffusion_checkpoint=outputs/results/full_budget/diffusion
      'label=genima (pixel model ${full_budget_steps} steps)' out_dir=outputs/results/scaling/genima/full_budget
    deps: [outputs/results/checkpoints/controller, outputs/results/full_budget/diffusion, src/genima/evaluate,
           src/genima/agents]
    params:
      - ${P}: [eval]
    outs:
      - outputs/results/scaling/genima/full_budget: {persist: true}

  report:
    wdir: ../..
    cmd: genima report --config ${P}
    deps: [outputs/results/eval, outputs/results/eval_targets, outputs/results/scaling, src/genima/report]
    params:
      - ${P}: [report]
    outs:
      - outputs/results/report

# What `dvc exp show` lists for each experiment (paths relative to this file).
metrics:
  - ../../outputs/results/eval/genima/metrics.json
  - ../../outputs/results/eval/genima-rendered/metrics.json
  - ../../outputs/results/eval/oracle/metrics.json
  - ../../outputs/results/eval/geometric/metrics.json
  - ../../outputs/results/eval/act/metrics.json
  - ../../outputs/results/eval/diffusion-policy/metrics.json
  - ../../outputs/results/eval/susie/metrics.json
  - ../../outputs/results/eval/expert/metrics.json
  - ../../outputs/results/eval_targets/target_accuracy.json
