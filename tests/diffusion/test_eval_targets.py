"""`genima eval targets`' fit score on a real collected and rendered episode: the arm configuration read off the
drawings, scored in millimetres against the demonstration's target K steps ahead."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from genima.cli import main
from genima.data.store import EpisodeStore
from genima.diffusion.eval_targets import FitScore
from genima.targets.tiling import untile


@pytest.fixture(scope="module")
def rendered(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("fit")
    assert main(["collect", f"out_dir={root / 'demos'}", "episodes_per_task=1", "workers=1",
                 "tasks=[push_button]"]) == 0
    assert main(["render", f"demos={root / 'demos'}", f"out_dir={root / 'targets'}", "variants=[diffusion]",
                 "workers=1"]) == 0
    return root


def _score(root: Path, shift_px: int = 0) -> dict:
    store = EpisodeStore(root / "targets" / "diffusion")
    extra = store.info.extra
    fit = FitScore(EpisodeStore(extra["source"]), extra["spheres"], int(extra["K"]), int(extra["view_size"]))
    key = store.keys()[0]
    with store.open(key) as r:
        for step in range(0, r.num_steps, 10):
            drawn = untile(np.asarray(r["target"][step]))  # the ground truth: a perfect drawing
            observed = untile(np.asarray(r["observation"][step]))
            if shift_px:  # the same drawing, every view's spheres moved right
                drawn = np.where(drawn != observed, drawn, observed)
                drawn = np.concatenate([observed[:, :, :shift_px], drawn[:, :, :-shift_px]], axis=2)
            fit.add(str(key), step, drawn, observed)
    return fit.summary()


@pytest.mark.slow
def test_perfect_drawings_fit_within_a_centimetre_and_shifted_ones_do_not(rendered: Path) -> None:
    perfect = _score(rendered)
    assert perfect["fit_error_mm"]["gripper"]["median"] < 10.0
    assert set(perfect["fit_error_mm"]) == {"gripper", "joint2", "joint4", "joint6", "tcp"}
    shifted = _score(rendered, shift_px=3)
    assert shifted["fit_error_mm"]["gripper"]["median"] > perfect["fit_error_mm"]["gripper"]["median"] + 10.0

