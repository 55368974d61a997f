#!/usr/bin/env bash
# Whether the code of the workspace gives the same results as the code of REV on the results profile's data:
# a short controller training (its weights compared bit for bit) and one evaluation episode per task of each
# learned agent (success, steps, queries and end reason compared), both run with REV's source and with ours.
#   scripts/same_results.sh REV [AGENTS...]      # default agents: oracle genima act
# When a pipeline's stages are out of date only because a source folder changed (`dvc status` lists nothing but
# src/... under "changed deps") and this prints "same", `dvc commit` those stages instead of rerunning them
# (docs/decisions.md, "Results pipeline"). Needs the results pipeline's outputs (demos, targets, checkpoints).
set -euo pipefail
cd "$(dirname "$0")/.."
REV=${1:?usage: scripts/same_results.sh REV [AGENTS...]}; shift
if (($#)); then AGENTS=("$@"); else AGENTS=(oracle genima act); fi
P=pipelines/results/params.yaml
R=outputs/results
OUT=outputs/same_results
PY="${GENIMA_VENV:-.venv}/bin/python"
export WANDB_MODE=offline WANDB_SILENT=true HF_HUB_OFFLINE=1 MUJOCO_GL=${MUJOCO_GL:-egl} OMP_NUM_THREADS=1
rm -rf "$OUT" && mkdir -p "$OUT"
git worktree remove --force "$OUT/rev-src" 2>/dev/null || true
git worktree add --detach "$OUT/rev-src" "$REV" >/dev/null
trap 'git worktree remove --force "$OUT/rev-src" 2>/dev/null || true' EXIT
declare -A CONTROLLER=([oracle]=$R/checkpoints/controller [genima]=$R/checkpoints/controller
                       [act]=$R/checkpoints/act_baseline [diffusion-policy]=$R/checkpoints/dp_baseline
                       [susie]=$R/checkpoints/act_baseline [geometric]=$R/demos/train
                       [expert]=$R/demos/train)
declare -A DIFFUSION=([oracle]=$R/demos/train [genima]=$R/checkpoints/diffusion [act]=$R/demos/train
                      [diffusion-policy]=$R/demos/train [susie]=$R/checkpoints/susie
                      [geometric]=$R/checkpoints/diffusion [expert]=$R/demos/train)
for side in rev ours; do
  src=$([[ $side == rev ]] && echo "$OUT/rev-src/src" || echo src)
  # each side reads its own profile: REV's code may not know a section added since
  params=$([[ $side == rev ]] && echo "$OUT/rev-src/$P" || echo "$P")
  echo "same_results: $side ($([[ $side == rev ]] && echo "$REV" || echo workspace)): controller training, 10 steps"
  PYTHONPATH="$src" "$PY" -m genima train controller --config "$params" --section train_controller \
    trainer.max_steps=10 trainer.checkpoint_every_n_steps=10 trainer.val_every_n_steps=1000 trainer.cpu_threads=1 \
    "out_dir=$OUT/$side/controller" > "$OUT/$side-controller.log" 2>&1
  for agent in "${AGENTS[@]}"; do
    echo "same_results: $side: eval $agent, one episode per task"
    PYTHONPATH="$src" "$PY" -m genima eval --config "$params" "agent=$agent" episodes=1 checkpoints=1 videos=0 \
      workers=1 "controller_checkpoint=${CONTROLLER[$agent]}" "diffusion_checkpoint=${DIFFUSION[$agent]}" \
      "out_dir=$OUT/$side/eval-$agent" > "$OUT/$side-eval-$agent.log" 2>&1
  done
done
"$PY" - "$OUT" <<'EOF'
import json, sys
from pathlib import Path

from safetensors.torch import load_file

out = Path(sys.argv[1])
differences = []
rev, ours = (load_file(out / s / "controller/checkpoints/last/model.safetensors") for s in ("rev", "ours"))
if rev.keys() != ours.keys() or any(not rev[k].equal(ours[k]) for k in rev):
    differences.append("controller weights after 10 steps")
compared = 0
for folder in sorted((out / "rev").glob("eval-*")):
    for episode in sorted(folder.glob("episodes/**/*.json")):
        compared += 1
        mine = out / "ours" / episode.relative_to(out / "rev")
        keys = ("success", "steps", "queries", "reason")
        a = json.loads(episode.read_text())
        b = json.loads(mine.read_text()) if mine.exists() else {}
        if any(a.get(k) != b.get(k) for k in keys):
            differences.append(f"{episode.relative_to(out / 'rev')}: {[a.get(k) for k in keys]} vs "
                               f"{[b.get(k) for k in keys]}")
if not compared:
    differences.append("no episodes were written (see the eval logs in " + str(out) + ")")
print(f"same_results: {compared} episodes and the controller weights compared: "
      + ("same" if not differences else "DIFFERENT:\n  " + "\n  ".join(differences)))
sys.exit(1 if differences else 0)
EOF
