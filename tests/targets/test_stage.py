"""`genima render` end to end on a tiny synthetic demos dataset (no simulator needed)."""

from __future__ import annotations

import json
import os

import h5py
import numpy as np
import pytest

from genima.cli import main
from genima.constants import VIEW_ORDER
from genima.data.schema import EpisodeKey
from genima.data.store import EpisodeStore
from genima.identity import StaleOutputs
from genima.sections import load_config
from genima.targets.config import VARIANTS
from genima.targets.prompt import make_prompt
from genima.targets.stage import RenderError, run
from genima.targets.synthetic import write_synthetic_demos
from genima.targets.tiling import untile

K, S = 4, 32


def render_cfg(demos, out, **over):
    args = [f"demos={demos}", f"out_dir={out}", f"K={K}", f"view_size={S}", "workers=1",
            *[f"{k}={v}" for k, v in over.items()]]
    return load_config("render", overrides=args)


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    root = tmp_path_factory.mktemp("render")
    demos = write_synthetic_demos(root / "demos", episodes=2, num_steps=10, image_size=48)
    assert run(render_cfg(demos.root, root / "out")) == 0
    return demos, root / "out"


def test_all_five_outputs_follow_the_contract(rendered):
    demos, out = rendered
    key = EpisodeKey("reach_target", 1)
    with demos.open(key) as r:
        T, goal, task = r.num_steps, r.meta["goal"], r.meta["task"]
        grip = r["gripper_open"][()]
    kinds = {"diffusion": "diffusion_pairs", "susie": "susie_pairs", "controller": "controller_samples",
             "controller_full_context": "controller_samples", "controller_rgb": "controller_samples"}
    data = {}
    for variant in VARIANTS:
        st = EpisodeStore(out / variant)
        assert st.info.kind == kinds[variant]
        assert st.info.view_order == list(VIEW_ORDER) and st.info.image_size == S
        extra = st.info.extra
        assert extra["K"] == K and extra["view_size"] == S and extra["tiled"] is True
        assert extra["view_order"] == list(VIEW_ORDER) and extra["source"] == str(demos.root)
        assert extra["spheres"]["radius_m"]["front"] == 0.08 and extra["render"]["K"] == K
        assert st.keys() == demos.keys()
        meta, data[variant] = st.read(key)
        assert meta["task"] == task and meta["goal"] == goal
    d = data["diffusion"]
    assert d["observation"].shape == (T, 2 * S, 2 * S, 3) and d["target"].shape == (T, 2 * S, 2 * S, 3)
    assert d["sphere_uv"].shape == (T, 4, 4, 2) and d["sphere_uv"].dtype == np.float32
    assert d["sphere_visible"].shape == (T, 4, 4) and d["sphere_visible"].any()
    np.testing.assert_array_equal(d["target_gripper_open"], grip[np.minimum(np.arange(T) + K, T - 1)])
    meta = EpisodeStore(out / "diffusion").read(key)[0]
    assert meta["prompt"] == make_prompt(task, goal) and goal in meta["prompt"]
    # Spheres are drawn on the observation; elsewhere the target is the observation itself.
    changed = (d["target"] != d["observation"]).any(-1)
    assert 0.001 < changed.mean() < 0.5
    s = data["susie"]
    np.testing.assert_array_equal(s["observation"], d["observation"])
    np.testing.assert_array_equal(s["target"][0], s["observation"][K])
    np.testing.assert_array_equal(s["target"][-1], s["observation"][-1])
    for variant in ("controller", "controller_full_context", "controller_rgb"):
        c = data[variant]
        assert c["views"].shape == (T, 4, S, S, 3)
        assert c["joint_positions"].shape == (T, 7) and c["actions"].shape == (T, 8)
    np.testing.assert_array_equal(data["controller_rgb"]["views"][3], untile(d["observation"][3]))
    np.testing.assert_array_equal(data["controller_full_context"]["views"][3], untile(d["target"][3]))
    # Controller views: the same spheres, but over random backgrounds instead of the scene.
    ctl, full = data["controller"]["views"], data["controller_full_context"]["views"]
    assert (ctl != full).any(-1).mean() > 0.5


def test_render_is_deterministic_and_independent_of_workers(rendered, tmp_path):
    demos, out = rendered
    assert run(render_cfg(demos.root, tmp_path / "again", workers=2, variants="[controller]")) == 0
    key = EpisodeKey("reach_target", 0)
    a = EpisodeStore(out / "controller").read(key)[1]
    b = EpisodeStore(tmp_path / "again" / "controller").read(key)[1]
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])


def test_resume_skips_finished_episodes(tmp_path):
    demos = write_synthetic_demos(tmp_path / "demos", episodes=3, num_steps=5, image_size=32)
    cfg = render_cfg(demos.root, tmp_path / "out", variants="[diffusion,controller]")
    run(cfg)
    done = tmp_path / "out" / "controller" / "episodes" / "reach_target"
    stamps = {p.name: p.stat().st_mtime_ns for p in done.iterdir()}
    os.unlink(done / "000001.h5")  # as if interrupted before this episode's controller output
    run(cfg)
    assert sorted(p.name for p in done.iterdir()) == sorted(stamps)
    assert (done / "000000.h5").stat().st_mtime_ns == stamps["000000.h5"]
    assert (done / "000002.h5").stat().st_mtime_ns == stamps["000002.h5"]
    with pytest.raises(StaleOutputs, match="renderings of another run"):
        run(render_cfg(demos.root, tmp_path / "out", variants="[diffusion]", K=K + 1))



def test_renderings_of_other_rendering_code_are_not_resumed(tmp_path, monkeypatch):
    import genima.targets.stage

    demos = write_synthetic_demos(tmp_path / "demos", episodes=1, num_steps=5, image_size=32)
    run(render_cfg(demos.root, tmp_path / "out", variants="[controller]"))
    monkeypatch.setattr(genima.targets.stage, "code_identity", lambda command: "another-version")
    with pytest.raises(StaleOutputs, match=r"code was '[0-9a-f]{16}', now 'another-version'"):
        run(render_cfg(demos.root, tmp_path / "out", variants="[controller]"))


def test_on_stale_replace_rerenders_with_the_new_settings(tmp_path, monkeypatch):
    """What `dvc exp run -S render.K=...` needs: persisted outputs of other settings are redone, not refused."""
    demos = write_synthetic_demos(tmp_path / "demos", episodes=1, num_steps=5, image_size=32)
    out = tmp_path / "out"
    run(render_cfg(demos.root, out, variants="[diffusion]"))
    monkeypatch.setenv("GENIMA_ON_STALE", "replace")
    run(render_cfg(demos.root, out, variants="[diffusion]", K=K + 1))
    assert EpisodeStore(out / "diffusion").info.extra["K"] == K + 1
    with EpisodeStore(out / "diffusion").open(EpisodeKey("reach_target", 0)) as r:
        assert r.meta["K"] == K + 1


def test_corrupt_or_missing_episode_is_named_and_nothing_is_written(tmp_path, capsys):
    demos = write_synthetic_demos(tmp_path / "demos", episodes=2, num_steps=4, image_size=32)
    bad = demos.path(EpisodeKey("reach_target", 1))
    bad.write_bytes(bad.read_bytes()[:2000])  # truncated
    code = main(["render", f"demos={demos.root}", f"out_dir={tmp_path / 'out'}", "workers=1", f"view_size={S}"])
    assert code != 0
    err = capsys.readouterr().err
    assert "reach_target/000001" in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()
    with pytest.raises(FileNotFoundError):
        run(render_cfg(tmp_path / "nowhere", tmp_path / "out"))


def test_episode_that_fails_mid_render_leaves_no_partial_output(tmp_path):
    demos = write_synthetic_demos(tmp_path / "demos", episodes=2, num_steps=4, image_size=32)
    with h5py.File(demos.path(EpisodeKey("reach_target", 1)), "r+") as f:
        poses = f["link_poses"]
        poses[3, 0, 0, 0] = np.nan  # readable, structurally fine, but not drawable
    with pytest.raises(Exception, match="non-finite"):
        run(render_cfg(demos.root, tmp_path / "out"))
    for variant in VARIANTS:
        d = tmp_path / "out" / variant / "episodes" / "reach_target"
        assert sorted(p.name for p in d.iterdir()) == ["000000.h5"], variant  # no temporaries, no half episode


def test_wrong_view_order_or_kind_is_refused(rendered, tmp_path):
    demos, out = rendered
    with pytest.raises(RenderError, match="demos"):
        run(render_cfg(out / "diffusion", tmp_path / "x"))
    info_path = demos.root / "dataset.json"
    info = json.loads(info_path.read_text())
    wrong = tmp_path / "wrong"
    wrong.mkdir()
    info["view_order"] = ["front", "wrist", "right_shoulder", "left_shoulder"]
    (wrong / "dataset.json").write_text(json.dumps(info))
    with pytest.raises(RenderError, match="view order"):
        run(render_cfg(wrong, tmp_path / "x"))
    info["view_order"] = list(VIEW_ORDER)
    info["schema_version"] = 99
    (wrong / "dataset.json").write_text(json.dumps(info))
    with pytest.raises(RenderError, match="schema version"):
        run(render_cfg(wrong, tmp_path / "x"))


def test_untiled_and_no_stripe_variants(tmp_path):
    demos = write_synthetic_demos(tmp_path / "demos", episodes=1, num_steps=3, image_size=32)
    run(render_cfg(demos.root, tmp_path / "out", tiled="false", variants="[diffusion]", **{"spheres.stripes": "false"}))
    st = EpisodeStore(tmp_path / "out" / "diffusion")
    assert st.info.extra["tiled"] is False and st.info.extra["spheres"]["stripes"] is False
    _, arrays = st.read(EpisodeKey("reach_target", 0))
    assert arrays["observation"].shape == (3, 4, S, S, 3) and arrays["target"].shape == (3, 4, S, S, 3)


def test_other_demonstrations_are_another_run_and_a_copy_elsewhere_is_not(tmp_path):
    import shutil

    demos = write_synthetic_demos(tmp_path / "demos", episodes=1, num_steps=4, image_size=32)
    run(render_cfg(demos.root, tmp_path / "out", variants="[diffusion]"))
    moved = tmp_path / "moved"
    shutil.copytree(demos.root, moved)
    run(render_cfg(moved, tmp_path / "out", variants="[diffusion]"))  # the same demos at another path: resumes
    other = EpisodeStore(moved)
    other.update_extra(collect={"seed": 99, "split": "train"})
    with pytest.raises(StaleOutputs, match=r"demos\.collect"):
        run(render_cfg(moved, tmp_path / "out", variants="[diffusion]"))
