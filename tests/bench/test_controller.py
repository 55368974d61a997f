from genima.bench.config import BenchConfig
from genima.bench.controller import latency_table


def test_latency_table_times_native_and_resized_models():
    cfg = BenchConfig(controller_latency_models=["cpu"], controller_latency_sizes=[32],
                      controller_latency_resize_to=[16, 64], controller_iters=2, controller_compile=False)
    rows = latency_table(cfg)
    native = [r for r in rows if r["model_view_size"] == 32]
    resized = [r for r in rows if r["model_view_size"] != 32]
    assert len(native) == 3 and [r["model_view_size"] for r in resized] == [16]  # 64 > 32 is not a downscale
    assert "resized in the call" in resized[0]["variant"]
    for r in rows:
        assert "error" not in r and len(r["times"]) == 2 and r["ms"] > 0 and r["hz"] == 1e3 / r["ms"]
    assert native[0]["speedup"] == 1.0  # the ratio column is against the per-view baseline


def test_latency_of_a_trained_checkpoint_fed_larger_views(tmp_path):
    """`controller_latency_checkpoint`: a real 2-step `genima train controller` run on 32-px views, timed on
    64-px views resized to its size inside the call."""
    from control.helpers import make_controller_store, tiny_controller_config
    from genima.control.config import TrainControllerConfig
    from genima.control.train import run as train

    make_controller_store(tmp_path / "targets" / "controller", episodes=2, steps=8, size=32)
    train_cfg = TrainControllerConfig(data=str(tmp_path / "targets"), out_dir=str(tmp_path / "run"),
                                      controller=tiny_controller_config(chunk_size=4))
    t = train_cfg.trainer
    t.max_steps, t.batch_size, t.val_every_n_steps, t.checkpoint_every_n_steps = 2, 4, 1000, 2
    t.tracking.wandb, t.tracking.local = "disabled", "none"
    train(train_cfg)
    cfg = BenchConfig(controller_latency_models=[], controller_latency_sizes=[64],
                      controller_latency_checkpoint=str(tmp_path / "run"), controller_iters=2, controller_compile=False)
    (row,) = latency_table(cfg)
    assert row["model"] == "checkpoint" and row["model_view_size"] == 32 and row["view_size"] == 64
    assert "error" not in row and row["ms"] > 0
