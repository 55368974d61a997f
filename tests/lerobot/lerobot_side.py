"""Run by the real ``lerobot`` in its own environment (scripts/lerobot_env.sh), not by pytest: open a genima
export with ``LeRobotDataset``, check its frames against the values the test expects, then take training steps
of LeRobot's ACT policy on it. Prints one JSON line with what it saw.

Usage: python lerobot_side.py ROOT EXPECTED.json
"""

import json
import sys

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.act.configuration_act import ACTConfig
from lerobot.policies.factory import make_policy, make_pre_post_processors
from torch.utils.data import DataLoader

root, expected_path = sys.argv[1], sys.argv[2]
with open(expected_path) as fh:
    expected = json.load(fh)
ds = LeRobotDataset(expected["repo_id"], root=root)
seen = {"frames": len(ds), "episodes": ds.meta.total_episodes, "fps": ds.fps, "tasks": sorted(ds.meta.tasks.index),
        "camera_keys": ds.meta.camera_keys}
for probe in expected["probes"]:
    item = ds[probe["index"]]
    assert int(item["episode_index"]) == probe["episode_index"], (item["episode_index"], probe)
    assert int(item["frame_index"]) == probe["frame_index"]
    assert item["task"] == probe["task"], (item["task"], probe["task"])
    state = item["observation.state"].tolist()
    assert state == probe["state"], (state, probe["state"])
    for key, pixel_sum in probe["pixel_sums"].items():
        image = item[key]  # (3, H, W) float in [0, 1]
        assert tuple(image.shape) == tuple(probe["image_shape"]), image.shape
        got = int(torch.round(image * 255).to(torch.int64).sum())
        assert got == pixel_sum, (key, got, pixel_sum)
seen["probes_checked"] = len(expected["probes"])

# LeRobot's ACT, small, trained a few steps on the export (no pretrained backbone: nothing is downloaded)
cfg = ACTConfig(chunk_size=4, n_action_steps=4, dim_model=32, dim_feedforward=64, n_heads=2, n_encoder_layers=1,
                n_decoder_layers=1, n_vae_encoder_layers=1, latent_dim=8, pretrained_backbone_weights=None,
                device="cpu", push_to_hub=False)
train = LeRobotDataset(expected["repo_id"], root=root,
                       delta_timestamps={"action": [i / ds.fps for i in range(cfg.chunk_size)]})
policy = make_policy(cfg, ds_meta=train.meta)
preprocess, _ = make_pre_post_processors(cfg, dataset_stats=train.meta.stats)
optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-4)
losses = []
loader = DataLoader(train, batch_size=4, shuffle=True, generator=torch.Generator().manual_seed(0))
for step, batch in enumerate(loader):
    loss, _ = policy.forward(preprocess(batch))
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()
    losses.append(float(loss.detach()))
    if step == 2:
        break
seen["input_features"] = sorted(policy.config.input_features)
seen["losses"] = losses
print(json.dumps(seen))
