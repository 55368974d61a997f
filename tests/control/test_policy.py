"""Controller.load / predict on controller folders (config.json + model.safetensors, what training writes
beside each checkpoint), and on the pickled .ckpt files an older genima wrote."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from genima.constants import VIEW_ORDER
from genima.control.module import ControllerModule
from genima.control.normalize import compute_stats
from genima.control.policy import (
    CONFIG_FILE,
    LEGACY_FORMAT,
    LEGACY_KEY,
    WEIGHTS_FILE,
    Controller,
    ControllerInputError,
    TemporalEnsembler,
)
from genima.data.language import HashedTextEncoder
from genima.training.checkpoint_files import UntrustedCheckpointError, unsafe_globals

from .helpers import GOALS, tiny_controller_config


def _save(module: ControllerModule, folder, **meta_changes) -> None:
    module.save_artifacts(folder)
    meta = json.loads((folder / CONFIG_FILE).read_text())
    (folder / CONFIG_FILE).write_text(json.dumps({**meta, **meta_changes}))


def _save_legacy(module: ControllerModule, path) -> None:
    """A checkpoint as an older genima wrote it: one pickled file, numpy RNG state included."""
    meta = {**module.spec.to_json(), "format": LEGACY_FORMAT}
    del meta["kind"]
    torch.save({"state_dict": module.state_dict(), LEGACY_KEY: meta, "global_step": 0,
                "callbacks": {"RNGStateCallback": {"numpy": np.random.get_state()}}}, path)


@pytest.fixture(params=["act", "diffusion-policy"])
def saved(request, controller_store, tmp_path):
    torch.manual_seed(0)
    cfg = tiny_controller_config(request.param)
    module = ControllerModule(cfg, compute_stats(controller_store, controller_store.keys()), 32, 4, 32).eval()
    path = tmp_path / "c"
    _save(module, path)
    return module, path, controller_store


def _inputs(store):
    _, a = store.read(store.keys()[0])
    return a["views"][3], a["joint_positions"][3], float(a["gripper_open"][3])


def test_loaded_controller_predicts_exactly_what_the_trained_module_does(saved):
    module, path, store = saved
    views, joints, gripper = _inputs(store)
    c = Controller.load(path)
    out = c.predict(views, joints, gripper, GOALS[0])
    v = torch.from_numpy(views).permute(0, 3, 1, 2)[None].float() / 255
    lang = torch.from_numpy(HashedTextEncoder(32).encode([GOALS[0]]))
    with torch.no_grad():
        ref = module.policy.predict(v, torch.tensor(joints, dtype=torch.float32)[None],
                                    torch.tensor([gripper]), lang)[0].numpy()
    np.testing.assert_array_equal(out[:, :7], ref[:, :7].astype(np.float64))
    np.testing.assert_array_equal(out[:, 7], (ref[:, 7] >= 0.5).astype(np.float64))
    np.testing.assert_array_equal(Controller.load(path).predict(views, joints, gripper, GOALS[0]), out)
    for k, v in compute_stats(store, store.keys()).items():
        np.testing.assert_allclose(c.stats[k], v, rtol=1e-6)


def test_views_as_a_dict_follow_the_stored_order(saved):
    _, path, store = saved
    views, joints, gripper = _inputs(store)
    c = Controller.load(path)
    as_dict = {name: views[i] for i, name in reversed(list(enumerate(VIEW_ORDER)))}
    np.testing.assert_array_equal(c.predict(as_dict, joints, gripper, GOALS[1]),
                                  c.predict(views, joints, gripper, GOALS[1]))
    del as_dict["front"]
    with pytest.raises(ControllerInputError, match=r"lack the controller's views \['front'\]"):
        c.predict(as_dict, joints, gripper, GOALS[1])


def test_bad_inputs_name_what_differs(saved):
    _, path, store = saved
    views, joints, gripper = _inputs(store)
    c = Controller.load(path)
    with pytest.raises(ControllerInputError, match="trained on 32x32"):
        c.predict(np.zeros((4, 64, 64, 3), np.uint8), joints, gripper, GOALS[0])
    with pytest.raises(ControllerInputError, match="got 3 views, the controller was trained on 4"):
        c.predict(views[:3], joints, gripper, GOALS[0])
    with pytest.raises(ControllerInputError, match="must be uint8"):
        c.predict(views.astype(np.float32), joints, gripper, GOALS[0])
    with pytest.raises(ControllerInputError, match=r"joint_positions must be \(7,\)"):
        c.predict(views, np.zeros(8), gripper, GOALS[0])
    with pytest.raises(ControllerInputError, match="NaN"):
        c.predict(views, np.full(7, np.nan), gripper, GOALS[0])


def test_controllers_of_another_view_order_or_action_dim_are_refused(saved, tmp_path):
    module, _, _ = saved
    _save(module, tmp_path / "order", view_order=["front", "wrist", "right_shoulder", "left_shoulder"])
    with pytest.raises(ControllerInputError, match=r"order/config.json: trained with view order \['front', 'wrist'"):
        Controller.load(tmp_path / "order")
    _save(module, tmp_path / "dim", action_dim=9)
    with pytest.raises(ControllerInputError, match=r"dim/config.json: trained for action dimension 9"):
        Controller.load(tmp_path / "dim")
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / CONFIG_FILE).write_text('{"_class_name": "UNet2DModel"}')
    with pytest.raises(ControllerInputError, match="not a genima controller"):
        Controller.load(tmp_path / "other")
    _save(module, tmp_path / "junk")
    (tmp_path / "junk" / WEIGHTS_FILE).write_bytes(b"not safetensors")
    with pytest.raises(ControllerInputError, match=r"model\.safetensors: cannot be read"):
        Controller.load(tmp_path / "junk")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match=r"no controller in .*empty/checkpoints"):
        Controller.load(tmp_path / "empty")
    torch.save({"state_dict": {}, "global_step": 3}, tmp_path / "state.ckpt")  # a training state, no folder
    with pytest.raises(ControllerInputError, match=r"state\.ckpt: no controller folder"):
        Controller.load(tmp_path / "state.ckpt")
    (tmp_path / "garbage.ckpt").write_bytes(b"not a checkpoint")
    with pytest.raises(ControllerInputError, match=r"garbage\.ckpt: cannot be read"):
        Controller.load(tmp_path / "garbage.ckpt")


def test_a_pickled_checkpoint_of_an_older_genima_is_refused_unless_trusted(saved, tmp_path):
    module, folder, store = saved
    legacy = tmp_path / "old" / "checkpoints" / "step-000004.ckpt"
    legacy.parent.mkdir(parents=True)
    _save_legacy(module, legacy)
    for path in (legacy, tmp_path / "old"):  # the file, or the run folder it belongs to
        with pytest.raises(UntrustedCheckpointError, match=r"genima checkpoint convert .*trust_checkpoint=true"):
            Controller.load(path)
    views, joints, gripper = _inputs(store)
    expected = Controller.load(folder).predict(views, joints, gripper, GOALS[0])
    trusted = Controller.load(legacy, trust_checkpoint=True)
    np.testing.assert_array_equal(trusted.predict(views, joints, gripper, GOALS[0]), expected)


def test_convert_rewrites_an_older_genimas_checkpoints_safely(saved, tmp_path):
    from genima.cli import main

    module, folder, store = saved
    legacy = tmp_path / "old" / "checkpoints" / "step-000004.ckpt"
    legacy.parent.mkdir(parents=True)
    _save_legacy(module, legacy)
    assert unsafe_globals(legacy)
    assert main(["checkpoint", "convert", str(tmp_path / "old")]) == 0
    assert unsafe_globals(legacy) == [] and (legacy.with_suffix("") / WEIGHTS_FILE).is_file()
    views, joints, gripper = _inputs(store)
    np.testing.assert_array_equal(Controller.load(tmp_path / "old").predict(views, joints, gripper, GOALS[0]),
                                  Controller.load(folder).predict(views, joints, gripper, GOALS[0]))
    assert main(["checkpoint", "convert", str(legacy)]) == 0  # nothing left to convert


def test_a_controller_folder_loads_without_the_training_code(saved):
    _, folder, _ = saved
    script = ("import sys, numpy as np\n"
              "from genima.control.policy import Controller\n"
              f"c = Controller.from_pretrained({str(folder)!r})\n"
              "out = c.predict(np.zeros((4, 32, 32, 3), np.uint8), np.zeros(7), 1.0, 'open the top drawer')\n"
              "assert out.shape == (c.chunk_size, 8)\n"
              "print(sorted(m for m in sys.modules if m.split('.')[0] in ('lightning', 'pytorch_lightning')))\n")
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip().splitlines()[-1] == "[]"


def test_temporal_ensembling_weights_older_predictions_first():
    ens = TemporalEnsembler(chunk_size=3, m=0.5)
    first = np.array([[0.0] * 7 + [1.0], [1.0] * 7 + [1.0], [2.0] * 7 + [0.0]])
    np.testing.assert_array_equal(ens.update(first), first[0])
    second = first.copy()
    second[:, :7] += 10
    a = ens.update(second)  # step 1: first[1] (w=1) and second[0] (w=exp(-0.5))
    w = np.exp(-0.5)
    np.testing.assert_allclose(a[:7], (1.0 + w * 10.0) / (1 + w))
    ens.reset()
    np.testing.assert_array_equal(ens.update(second), second[0])


def test_the_checkpoint_carries_the_render_config_of_its_training_data(saved, tmp_path):
    module = saved[0]
    module.render = {"K": 7, "view_size": 32}
    _save(module, tmp_path / "r")
    assert Controller.load(tmp_path / "r").render_config == {"K": 7, "view_size": 32}
    assert json.loads((tmp_path / "r" / CONFIG_FILE).read_text())["render"] == {"K": 7, "view_size": 32}


def test_a_controller_trained_on_some_views_picks_them_from_all_four(tmp_path):
    from genima.constants import VIEW_ORDER

    from .helpers import train_tiny_controller

    static = ["front", "right_shoulder", "left_shoulder"]
    c = Controller.load(train_tiny_controller(tmp_path, views=static))
    assert c.view_order == tuple(static) and c.num_views == 3
    g = np.random.default_rng(0)
    views = g.integers(0, 256, (len(VIEW_ORDER), 32, 32, 3), dtype=np.uint8)
    joints = np.zeros(7)
    picked = c.predict(views[1:], joints, True, GOALS[0])
    np.testing.assert_array_equal(c.predict(views, joints, True, GOALS[0]), picked)
    other_wrist = views.copy()
    other_wrist[0] = 255 - other_wrist[0]
    np.testing.assert_array_equal(c.predict(other_wrist, joints, True, GOALS[0]), picked)  # the wrist is not seen
    named = {n: views[i] for i, n in enumerate(VIEW_ORDER)}
    np.testing.assert_array_equal(c.predict(named, joints, True, GOALS[0]), picked)
    with pytest.raises(ControllerInputError, match=r"lack the controller's views \['front'\]"):
        c.predict({n: v for n, v in named.items() if n != "front"}, joints, True, GOALS[0])
    with pytest.raises(ControllerInputError, match="got 2 views"):
        c.predict(views[:2], joints, True, GOALS[0])


@pytest.mark.parametrize("views", [[], ["front", "wrist"], ["front", "front"]])
def test_controller_views_must_be_a_subset_in_view_order(views):
    from genima.config import ConfigError
    from genima.control.config import view_indices

    with pytest.raises(ConfigError, match=r"controller\.views"):
        view_indices(views)


def test_a_controller_with_raw_views_reads_them_from_the_observation(tmp_path):
    from genima.constants import VIEW_ORDER

    from .helpers import train_tiny_controller

    static = ["front", "right_shoulder", "left_shoulder"]
    c = Controller.load(train_tiny_controller(tmp_path, views=static, raw_views=["wrist"]))
    assert c.view_order == tuple(static) and c.raw_view_order == ("wrist",) and c.num_views == 4
    g = np.random.default_rng(0)
    drawn = g.integers(0, 256, (len(VIEW_ORDER), 32, 32, 3), dtype=np.uint8)
    observation = g.integers(0, 256, (len(VIEW_ORDER), 32, 32, 3), dtype=np.uint8)
    joints = np.zeros(7)
    with pytest.raises(ControllerInputError, match=r"raw views \['wrist'\]: pass the observation"):
        c.predict(drawn, joints, True, GOALS[0])
    chunk = c.predict(drawn, joints, True, GOALS[0], observation=observation)
    other = observation.copy()
    other[1:] = 255 - other[1:]  # the raw static views are not seen
    np.testing.assert_array_equal(c.predict(drawn, joints, True, GOALS[0], observation=other), chunk)
    other_drawn_wrist = drawn.copy()
    other_drawn_wrist[0] = 255 - other_drawn_wrist[0]  # nor the drawn wrist
    np.testing.assert_array_equal(c.predict(other_drawn_wrist, joints, True, GOALS[0], observation=observation),
                                  chunk)
    other[0] = 255 - observation[0]  # the raw wrist is
    assert not np.array_equal(c.predict(drawn, joints, True, GOALS[0], observation=other), chunk)
    np.testing.assert_array_equal(c.predict(drawn[1:], joints, True, GOALS[0], observation=observation[:1]), chunk)


def test_raw_views_must_be_a_subset_in_view_order_and_not_beside_raw_inputs():
    from genima.config import ConfigError
    from genima.control.config import ControllerConfig, raw_view_indices

    assert raw_view_indices(ControllerConfig(raw_views=[])) == []
    assert raw_view_indices(ControllerConfig(raw_views=["wrist", "front"])) == [0, 1]
    with pytest.raises(ConfigError, match=r"controller\.raw_views"):
        raw_view_indices(ControllerConfig(raw_views=["front", "wrist"]))
    with pytest.raises(ConfigError, match=r"controller\.raw_views.*controller\.inputs=rgb"):
        raw_view_indices(ControllerConfig(inputs="rgb", raw_views=["wrist"]))
