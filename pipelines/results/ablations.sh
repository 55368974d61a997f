#!/usr/bin/env bash
# The paper's Fig. 4 on our suite: one named DVC experiment per ablation of the results pipeline, each rerunning
# only the stages its overrides reach, from the committed base (the table1 results: commit
# pipelines/results/dvc.lock after `genima repro pipeline=pipelines/results/dvc.yaml name=table1`).
#   pipelines/results/ablations.sh [NAMES...]          # one after another in the workspace; rerun to resume
#   JOBS=2 pipelines/results/ablations.sh [NAMES...]   # two at a time through DVC's queue (no mid-run resume)
#   genima ablations list                              # the ablations and their overrides
#   genima ablations collect && genima report --config pipelines/results/params.yaml \
#       'results=[outputs/results/eval,outputs/results/ablations]'
# Every override is checked before anything runs; a bad one is named and nothing starts.
set -euo pipefail
cd "$(dirname "$0")/../.."
NAMES="[$(IFS=,; echo "$*")]"
if [[ "${JOBS:-1}" -gt 1 ]]; then
  genima ablations queue "names=$NAMES"
  # each stage of a queued experiment imports genima from its own copy's src/, not the workspace's editable
  # install: code edited in the workspace while the queue runs does not leak into the experiments
  PYTHONPATH=src dvc queue start --jobs "$JOBS"
  echo "follow with: dvc queue status; then genima ablations collect"
else
  genima ablations run "names=$NAMES"
fi
