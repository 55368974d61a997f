"""`genima report` on synthetic evaluation folders: Table-1 bolding, perturbation/ablation figures, dvc files."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from genima.evaluate.metrics import aggregate
from genima.fileio import write_json
from genima.report.config import ReportConfig
from genima.report.page import run as report
from genima.report.results import Table, find_runs


def make_run(root: Path, name: str, agent: str, rates: dict[str, tuple[int, int]], perturb=(), ablation="",
             ablation_value="", media=False) -> Path:
    """An eval folder like `genima eval` writes: eval_info.json from per-episode records (+ a target PNG)."""
    out = root / name
    records = []
    for task, (succ, n) in rates.items():
        records += [{"task": task, "success": i < succ, "steps": 20, "reason": "success" if i < succ else "timeout",
                     "time_s": {"controller": 0.1, "sim": 0.2}} for i in range(n)]
    info = {"label": "", "agent": agent, "perturb": list(perturb), "ablation": ablation,
            "ablation_value": ablation_value, "protocol": "one checkpoint", **aggregate(records, list(rates))}
    info["label"] = agent + (f" [{'+'.join(perturb)}]" if perturb else "")
    if media:
        tdir = out / "targets" / "open_drawer_0000"
        tdir.mkdir(parents=True)
        Image.fromarray(np.full((32, 32, 3), 200, np.uint8)).save(tdir / "query_000.png")
        info["targets"] = ["targets/open_drawer_0000"]
    write_json(out / "eval_info.json", info)
    return out


def test_table_bolds_the_best_of_each_row_including_ties(tmp_path):
    make_run(tmp_path, "g", "genima", {"open_drawer": (8, 10), "push_button": (5, 10)})
    make_run(tmp_path, "a", "act", {"open_drawer": (9, 10), "push_button": (5, 10)})
    runs = find_runs([tmp_path])
    table = Table.build(runs)
    labels = [r.label for r in table.columns]
    assert table.rows == ["open_drawer", "push_button", "average"]
    assert table.best[0] == {labels.index("act")}
    assert table.best[1] == {0, 1}  # a tie: both bold
    assert table.best[2] == {labels.index("act")}  # mean 0.7 vs 0.65


def test_report_writes_pages_figures_and_files_dvc_reads(tmp_path):
    res = tmp_path / "results"
    make_run(res, "genima", "genima", {"open_drawer": (8, 10), "push_button": (6, 10)}, media=True)
    make_run(res, "act", "act", {"open_drawer": (9, 10), "push_button": (2, 10)})
    make_run(res, "genima_light", "genima", {"open_drawer": (7, 10), "push_button": (6, 10)}, perturb=["lighting"])
    make_run(res, "act_light", "act", {"open_drawer": (3, 10), "push_button": (1, 10)}, perturb=["lighting"])
    for h, s in ((5, 3), (10, 6), (20, 8)):
        make_run(res, f"eh{h}", "genima", {"open_drawer": (s, 10)}, ablation="execution_horizon",
                 ablation_value=str(h))
    acc = tmp_path / "eval_targets"  # the shape `genima eval targets` writes
    write_json(acc / "target_accuracy.json", {"backend": "pixel", "frames": 40, "detection_rate": 0.95,
                                              "false_positive_rate": 0.1, "gripper_accuracy": 0.975,
                                              "centre_error_px": {"median": 0.6, "p90": 2.5},
                                              "per_link": {"tcp": {"centre_error_px": {"median": 0.4}}}})
    out = tmp_path / "report"
    tracked = tmp_path / "metrics.json"
    assert report(ReportConfig(results=[str(res)], out_dir=str(out), target_accuracy=[str(acc)],
                               metrics_file=str(tracked))) == 0

    md = (out / "report.md").read_text()
    # Table 1 layout: tasks as rows, the main agents as columns, best in bold; perturbed runs are not columns.
    assert "| Task | act | genima |" in md
    assert "| `open_drawer` | **90.0** | 80.0 |" in md
    assert "| `push_button` | 20.0 | **60.0** |" in md
    assert "| **average** | 55.0 | **70.0** |" in md
    html = (out / "report.html").read_text()
    assert '<td class="num best">90.0' in html and "plots/perturbations.png" in html
    assert "plots/ablation_execution_horizon.png" in html and "media/" in html
    for png in ("success_by_task", "perturbations", "ablation_execution_horizon"):
        assert Image.open(out / "plots" / f"{png}.png").size[0] > 200
    # dvc metrics: nested numbers; dvc plots: flat records in JSON and CSV.
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["genima"]["open_drawer"] == 0.8 and metrics["act"]["mean"] == 0.55
    assert json.loads(tracked.read_text()) == metrics  # the git-tracked copy for `dvc metrics diff`
    pert = json.loads((out / "plots" / "perturbations.json").read_text())
    assert {"perturbation": "lighting", "agent": "act", "success": 20.0} in pert
    assert {"perturbation": "none", "agent": "act", "success": 55.0} in pert
    abl = list(csv.DictReader((out / "plots" / "ablation_execution_horizon.csv").open()))
    assert [r["value"] for r in abl] == ["5", "10", "20"]  # numeric order
    rows = json.loads((out / "plots" / "success_by_task.json").read_text())
    assert {"task": "average", "agent": "genima", "success": 70.0} in rows
    assert "| eval_targets | pixel | 40 | 95.0 % | 10.0 % | 0.60 | 2.50 | 97.5 % |" in md
    assert metrics["targets/eval_targets"] == {"detection_rate": 0.95, "median_px": 0.6, "gripper_accuracy": 0.975}
    # A sample target image was copied next to the report.
    assert list((out / "media").rglob("*.png"))


def test_report_refuses_missing_results(tmp_path):
    import pytest

    from genima.report.results import ResultsError

    with pytest.raises(ResultsError, match=r"no eval_info\.json"):
        report(ReportConfig(results=[str(tmp_path)], out_dir=str(tmp_path / "r")))
    with pytest.raises(ResultsError, match="does not exist"):
        report(ReportConfig(results=[str(tmp_path / "nope")], out_dir=str(tmp_path / "r")))


def test_average_of_a_run_missing_tasks_is_marked(tmp_path):
    make_run(tmp_path, "e", "expert", {"open_drawer": (10, 10), "push_button": (10, 10)})
    make_run(tmp_path, "o", "oracle", {"open_drawer": (3, 10)})
    out = tmp_path / "report"
    assert report(ReportConfig(results=[str(tmp_path)], out_dir=str(out), target_accuracy=[])) == 0
    md = (out / "report.md").read_text()
    assert "| **average** | **100.0** | 30.0* |" in md and "mean over the tasks this agent was evaluated on" in md
    assert "| `push_button` | **100.0** | – |" in md


def test_held_out_region_runs_get_the_spatial_figure_with_their_training_placements(tmp_path):
    from genima.data.schema import DatasetInfo, EpisodeKey
    from genima.data.store import EpisodeStore

    demos = EpisodeStore.create(tmp_path / "demos", DatasetInfo(kind="demos", fps=20))
    for i, (u, v) in enumerate([(0.2, 0.3), (0.7, 0.1), (0.1, 0.8)]):
        demos.write(EpisodeKey("take_lid_off_saucepan", i), {"goal": "g", "extra": {"placement": [u, v]}},
                    {"joint_positions": np.zeros((2, 7))})
    run = make_run(tmp_path / "eval", "genima-test", "genima", {"take_lid_off_saucepan": (1, 2)})
    info = json.loads((run / "eval_info.json").read_text())
    info["config"] = {"sim": {"region": "test"}, "train_demos": str(tmp_path / "demos")}
    info["label"] = "genima (held-out region)"
    write_json(run / "eval_info.json", info)
    for i, (u, v, ok) in enumerate([(0.6, 0.7, True), (0.9, 0.55, False)]):
        write_json(run / "episodes" / "take_lid_off_saucepan" / f"{i:04d}.json",
                   {"task": "take_lid_off_saucepan", "index": i, "success": ok,
                    "reason": "success" if ok else "timeout", "placement": [u, v]})
    found = find_runs([tmp_path / "eval"])
    assert found[0].kind == "spatial" and len(found[0].placements()) == 2 and len(found[0].train_placements()) == 3
    out = tmp_path / "report"
    assert report(ReportConfig(results=[str(tmp_path / "eval")], out_dir=str(out), target_accuracy=[])) == 0
    assert (out / "plots" / "spatial.png").is_file()
    assert "Spatial generalization (paper Fig. 6)" in (out / "report.md").read_text()


def test_report_shows_the_drops_the_scaling_and_the_hallucination_score(tmp_path):
    res = tmp_path / "results"

    def episodes(run: Path, agent_scores: list[tuple[bool, float]] | None, oks: list[bool]) -> None:
        for i, ok in enumerate(oks):
            rec = {"task": "open_drawer", "index": i, "seed": 100 + i, "checkpoint": "", "success": ok,
                   "reason": "success" if ok else "timeout"}
            if agent_scores:
                rec["agent_info"] = {"fit_rms_px_mean": agent_scores[i][1]}
            write_json(run / "episodes" / "open_drawer" / f"{i:04d}.json", rec)

    oks = [True] * 6 + [False] * 4
    episodes(make_run(res, "oracle", "oracle", {"open_drawer": (8, 10)}), None, [True] * 8 + [False] * 2)
    episodes(make_run(res, "act", "act", {"open_drawer": (6, 10)}), None, oks)
    episodes(make_run(res, "act_light", "act", {"open_drawer": (2, 10)}, perturb=["lighting"]), None,
             [True] * 2 + [False] * 8)
    scores = [(ok, 0.5 + 0.1 * i if ok else 3.0 + i) for i, ok in enumerate(oks)]
    episodes(make_run(res, "geometric", "geometric", {"open_drawer": (6, 10)}), scores, oks)
    train = tmp_path / "diffusion"
    (train / "checkpoints" / "step-000500").mkdir(parents=True)
    write_json(train / "cpu_time.json", {"500": 12.5})
    write_json(tmp_path / "scaling" / "t500" / "target_accuracy.json", {
        "checkpoint": str(train / "checkpoints" / "step-000500"), "view_size": 64,
        "centre_error_px": {"median": 1.25, "p90": 3.0}})
    out = tmp_path / "report"
    assert report(ReportConfig(results=[str(res)], out_dir=str(out), target_accuracy=[],
                               scaling=[str(tmp_path / "scaling")])) == 0
    md = (out / "report.md").read_text()
    assert "## Perturbation drops (paper Fig. 5)" in md
    headings = [line for line in md.splitlines() if line.startswith("## ")]
    assert len(headings) == len(set(headings))  # each chart sits in its table's section, under one heading
    scaling = md.split("## Scaling with training compute")[1]
    assert scaling.index("plots/scaling.png") < scaling.index("| error | 500 |")
    assert "| act | lighting | 60.0 | 20.0 | +40.0 | 10 |" in md  # paired on the same ten seeds
    assert "| scaling (error) |" not in md and "| error | 500 | 12.5 | 64 | 1.25 | 3.00 |" in md
    hallucination = next(line for line in md.splitlines() if line.startswith("| geometric |"))
    cells = [c.strip() for c in hallucination.strip("|").split("|")]
    assert cells[1:5] == ["6", "0.75", "4", "10.50"] and float(cells[5]) < 0.01  # failures score higher
    html = (out / "report.html").read_text()
    assert "Hallucination score" in html and "plots/perturbation_drops.png" in html and "plots/scaling.png" in html
    assert json.loads((out / "plots" / "perturbation_drops.json").read_text())[0]["drop"] == pytest.approx(0.4)


def test_a_recipe_retrained_from_several_seeds_is_pooled_over_them(tmp_path):
    """The seeds of the profile's recipe (a ``*_seed`` group) and of another setting (``6000-seed-<n>``) each pool
    into one row: their episodes per task, the mean over tasks, each seed's mean; a setting of one seed none."""
    res = tmp_path / "results"
    for seed, (drawer, button) in enumerate(((2, 8), (4, 6), (0, 7))):  # seed means 50, 50, 35
        make_run(res, f"cs{seed}", "genima", {"open_drawer": (drawer, 10), "push_button": (button, 10)},
                 ablation="controller_seed", ablation_value=str(seed))
    for value, (drawer, button) in (("3000", (2, 8)), ("6000", (5, 9)), ("6000-seed-1", (3, 7))):
        make_run(res, f"st{value}", "genima", {"open_drawer": (drawer, 10), "push_button": (button, 10)},
                 ablation="controller_steps", ablation_value=value)
    out = tmp_path / "report"
    assert report(ReportConfig(results=[str(res)], out_dir=str(out), target_accuracy=[])) == 0
    md = (out / "report.md").read_text()
    assert "## Over training seeds" in md
    # seeds 0, 1, 2: drawer 6/30, button 21/30; mean (20 + 70) / 2 = 45; std of 50, 50, 35 is 8.7
    assert ("| genima | controller seed | profile | 0, 1, 2 | 20.0 | 70.0 | **45.0** (33-58) | 50.0 / 50.0 / 35.0 "
            "| 8.7 | 60 |") in md
    assert "| genima | controller steps | 6000 | 0, 1 | 40.0 | 80.0 | **60.0**" in md
    records = json.loads((out / "plots" / "seed_pools.json").read_text())
    assert [(r["group"], r["setting"], r["seeds"]) for r in records] == [
        ("controller_seed", "profile", [0, 1, 2]), ("controller_steps", "6000", [0, 1])]  # 3000: one seed
