"""Config of `genima bench <what>`: each benchmark reports ratios against a baseline in the same run."""

from __future__ import annotations

from dataclasses import dataclass

from genima.config import choice, subset, value


@dataclass
class BenchConfig:
    out_dir: str = "outputs/bench"
    repeats: int = value(3, ge=1)
    profile: str = value("configs/paper.yaml", help="the profile the paper-size models are built from (random "
                                                    "weights: nothing is downloaded)")
    # store
    store_data: str = ""  # a demos dataset to take frames from; empty: synthetic render-like frames
    store_episodes: int = value(4, ge=1)
    store_steps: int = value(50, ge=1)
    store_image_size: int = value(256, ge=16)
    store_reads: int = value(300, ge=1)
    store_compression_levels: list[int] = value([9, 15], help="Zstd levels of our store to compare")
    # controller (genima bench controller): ACT latency at batch 1 and loader vs training-step throughput
    controller_iters: int = value(20, ge=1, help="timed ACT predictions per variant (after warm-up)")
    controller_latency_models: list[str] = subset(["paper", "cpu"], "paper", "cpu",
                                                  help="ACT sizes timed: paper (configs/paper.yaml), cpu (params.yaml)")
    controller_latency_sizes: list[int] = value([256], help="view sizes timed (paper: 256; the CPU profile trains "
                                                            "on 64)")
    controller_latency_resize_to: list[int] = value([64, 128], help="also time the CPU-profile ACT built for these "
                                                    "view sizes, fed the timed views resized in the call (the "
                                                    "agents' path)")
    controller_latency_checkpoint: str = value("", help="also time this trained controller (a checkpoint or run "
                                                        "folder), fed the timed views resized to its view size")
    controller_compile: bool = True  # also measure torch.compile (slow to compile on 2 cores)
    controller_loader_batches: int = value(8, ge=1, help="timed batches per loader setting")
    controller_batch_size: int = value(8, ge=1, help="batch of the loader and training-step measurements")
    controller_threads: int = value(0, ge=0, help="torch threads of the controller benchmark (0: torch's default)")
    controller_parts: list[str] = value(["latency", "throughput"], help="parts of the controller benchmark to run")
    # sim (genima bench sim): env steps/s with 4 views rendered, demos/min with 1 vs 2 collect workers
    sim_task: str = value("open_drawer", help="task of the sim benchmark")
    sim_image_sizes: list[int] = value([256, 128], help="view sizes timed (first = the paper's)")
    sim_steps: int = value(60, ge=1, help="timed env steps per setting")
    sim_collect_episodes: int = value(4, ge=1, help="demos collected per worker setting")
    sim_collect_image_size: int = value(128, ge=16)
    sim_workers: list[int] = value([1, 2], help="collect worker counts compared (the first is the baseline)")
    # eval (genima bench eval): episodes/min with 1 and 2 workers, and the time split per part
    eval_tasks: list[str] = value(["open_drawer"], help="tasks of the eval benchmark")
    eval_episodes: int = value(4, ge=1, help="episodes per task and run")
    eval_agents: list[str] = value(["expert", "genima"], help="agents measured (genima needs trained checkpoints)")
    eval_workers: list[int] = value([1, 2], help="worker counts compared (the first is the baseline)")
    eval_checkpoints: int = value(1, ge=1, help="the newest N checkpoints of each model per run (the paper's "
                                               "protocol: 3), all in one worker pool")
    eval_diffusion_checkpoint: str = "outputs/checkpoints/diffusion"
    eval_controller_checkpoint: str = "outputs/checkpoints/controller"
    eval_image_size: int = value(128, ge=16, help="camera images of the benchmark episodes")
    # render (genima bench render): pyrender vs the fast sphere renderer, and the render stage end to end
    render_frames: int = value(40, ge=1, help="frames of 4 views rendered by each renderer")
    render_size: int = value(256, ge=16, help="pixels per view of the renderer comparison")
    render_demos: str = value("", help="a demos dataset for the stage timing; empty: a synthetic one")
    render_stage_episodes: int = value(2, ge=1)
    render_stage_steps: int = value(40, ge=1)
    render_stage_image_size: int = value(128, ge=16)
    render_stage_view_size: int = value(64, ge=16)
    # diffusion (genima bench diffusion): real SD-Turbo architecture (random weights), tiled vs 4 views, steps
    diffusion_steps: list[int] = value([1, 4, 10], help="sampling steps compared at the tiled size (first = baseline)")
    diffusion_tiled_size: int = value(512, ge=64, help="tiled image (paper: 512 = 4 x 256 views)")
    diffusion_repeats: int = value(1, ge=1, help="timed calls per variant (best of)")
    diffusion_dtype: str = value("float32", help="float32 | bfloat16 | float16 (GPU)")
    diffusion_device: str = value("auto", help="auto | cpu | cuda")
    diffusion_compile: bool = value(False, help="also time torch.compile (UNet + ControlNet), GPU only sensible")
    # pixel (genima bench pixel): the pixel backend's tiled drawing alone, eager vs channels_last / torch.compile
    pixel_profiles: list[str] = value(["params.yaml", "pipelines/results/params.yaml"],
                                      help="profiles whose pixel model (random weights) and tiled size are timed")
    pixel_variants: list[str] = subset(["eager", "channels_last", "compile", "compile_channels_last",
                                        "compile_frozen_channels_last"], "eager", "channels_last", "compile",
                                       "compile_channels_last", "compile_frozen_channels_last",
                                       help="variants of the drawing path timed (eager, today's, is the baseline)")
    pixel_iters: int = value(20, ge=1, help="timed drawings per variant (after two untimed ones, whose time, "
                                            "compilation included, is the variant's start-up)")
    pixel_threads: int = value(1, ge=1, help="torch threads (the agents' evaluation workers use one)")
    # gpu (genima bench gpu): the prepared GPU check of the paper profile, one JSON (docs/benchmarks.md "gpu")
    gpu_parts: list[str] = subset(["train", "generate", "controller", "ddp"], "train", "generate", "controller",
                                  "ddp", help="parts of the GPU check to run")
    gpu_toy: bool | None = value(None, help="toy sizes (tiny diffusion model, 64-px tiles, 64-px ACT views, few "
                                            "steps); None: toy on a CPU, paper sizes on a GPU")
    gpu_dtype: str = choice("auto", "auto", "bfloat16", "float32",
                            help="training autocast and inference dtype; auto: bfloat16 where the GPU supports it")
    gpu_train_steps: int = value(50, ge=1, help="timed ControlNet training steps (after one warm-up step)")
    gpu_train_batches: list[int] = value([24, 32, 48, 64, 96, 128],
                                         help="training batches tried in order (first: the paper's 24) until one "
                                              "does not fit, then again with gradient checkpointing")
    gpu_probe_steps: int = value(2, ge=1, help="timed steps of each batch tried (after one warm-up step)")
    gpu_generate_steps: list[int] = value([1, 5, 10], help="sampling steps of the tiled vs per-view timing")
    gpu_controller_iters: int = value(50, ge=1, help="timed ACT predictions per variant")
    gpu_compile: bool = value(False, help="also time torch.compile of the ACT (a minute or two per variant)")
    gpu_ddp_steps: int = value(20, ge=1, help="steps of the 2-GPU DDP smoke run of `genima train controller`")
    # serve (genima bench serve): a policy server's overhead per query against calling the agent in process
    serve_queries: int = value(200, ge=1, help="timed queries per client (after warm-up)")
    serve_warmup: int = value(5, ge=0, help="untimed queries per client (and connection) first")
    serve_rounds: int = value(5, ge=1, help="the modes take turns this many times, each with its share of the "
                                          "queries (load changes of a shared machine hit all alike)")
    serve_clients: list[int] = value([1, 4], help="concurrent clients measured")
    serve_image_size: int = value(128, ge=16, help="the views each query sends (4 of them)")
    serve_view_size: int = value(64, ge=16, help="views of the random-weight CPU-profile ACT (its training size)")
    serve_controller_checkpoint: str = value("", help="serve this trained RGB controller (agent act) instead")
    serve_threads: int = value(1, ge=1, help="torch threads of the agent, in process and in the server alike")
