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
