#!/usr/bin/env bash
# Issue 13's three grids, one after another: the difficulty sweep, the paper-matched grid at
# the condition the sweep picks by its pre-stated criterion, then the feedback-error grid
# there. Every grid keeps its runs in its store, so after an interruption rerunning this
# script resumes where it stopped. Hours on 2 cores (eval/results/difficulty-sweep/TIMING.md).
#
#   nohup eval/issue13_chain.sh > issue13.log 2>&1 &      # from the repository root
#
# VOICEREWARD (default: voicereward) names the CLI; WORKERS (default 2) the local processes
# per grid (more than 2 needs more than 24 GB: a sweep worker holds 7 image sets, ~3 GB).
set -euo pipefail
VR=${VOICEREWARD:-voicereward}
WORKERS=${WORKERS:-2}
RESULTS=${RESULTS:-eval/results}

# The chosen condition, only from a complete sweep (10 runs in every cell of the condition).
chosen() {
    python3 - "$RESULTS/difficulty-sweep/sweep.json" <<'PY'
import json, sys
try:
    chosen = json.load(open(sys.argv[1]))["paper_matched"]
except FileNotFoundError:
    chosen = None
if chosen is None or chosen["runs"] < 10:
    sys.exit(f"the sweep is not complete (chosen: {chosen})")
print(chosen["nuisance"], chosen["eval_split"])
PY
}

# A complete sweep is not rerun (that would only rewrite its report's timing line).
if ! chosen > /dev/null 2>&1; then
    $VR experiment sweep --out "$RESULTS/difficulty-sweep" --workers "$WORKERS"
fi
read -r N S < <(chosen)
echo "paper-matched condition: nuisance $N, judged on $S"

$VR experiment --nuisance "$N" --eval-split "$S" --out "$RESULTS/paper-matched" \
    --workers "$WORKERS"
$VR experiment feedback-errors --nuisance "$N" --eval-split "$S" \
    --store "$RESULTS/paper-matched/runs.sqlite" --out "$RESULTS/feedback-errors" \
    --workers "$WORKERS"
