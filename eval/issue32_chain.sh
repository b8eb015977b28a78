#!/usr/bin/env bash
# Issue 32: the paper's optimizers at the rates their framework meant. Each step resumes from
# its own store (runs.sqlite beside its report) if interrupted; rerun the script to go on.
set -euo pipefail
cd "$(dirname "$0")/.."
export HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
vr=${VOICEREWARD:-.venv/bin/voicereward}
log() { echo "$(date -u +%H:%M:%S) $*"; }

# 1. the paper-matched grid's Adadelta rows (baseline and Consec-VF, voice trainer) at lr 1.0
log "paper-matched, adadelta lr 1.0"
$vr experiment --nuisance 0.2 --eval-split train --optimizers adadelta \
  --learning-rate adadelta=1.0 --out eval/results/paper-matched-adadelta-lr1
# 2. the difficulty sweep's Adadelta rows at lr 1.0 (10 runs per level, both splits)
log "difficulty sweep, adadelta lr 1.0"
$vr experiment sweep --optimizers adadelta --learning-rate adadelta=1.0 \
  --out eval/results/difficulty-sweep-adadelta-lr1
# 3. sensitivity: every optimizer's baseline at 0.1x and 10x Table 3's rate, paper-matched
#    condition, 10 runs each (1x: the committed paper-matched grid's baseline runs)
for rate in 0.0001 0.01; do
  log "sensitivity, lr $rate"
  $vr experiment --nuisance 0.2 --eval-split train --feedback none --runs 10 \
    --learning-rate "$rate" --out "eval/results/lr-sensitivity/lr$rate"
done
log "done"
