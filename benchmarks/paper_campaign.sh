#!/usr/bin/env bash
# The six-task campaign of results/paper/ and its companions, in the order they run. Every
# command is a resumable `bps sweep`: rerunning this script after any stop goes on where it
# stopped (finished runs are skipped, unfinished ones resume from their checkpoints).
#
#   nohup nice -n 10 benchmarks/paper_campaign.sh > campaign.log 2>&1 &
#
# docs/reproduce.md explains each part; results/decisions/ holds the rules written before them.
set -uo pipefail
cd "$(dirname "$0")/.."
BPS=${BPS:-.venv/bin/bps}

# CMA-ES on the campaign's seeds, beside it (one run at a time: cheap per episode).
$BPS sweep --methods cma-es --tasks inverted-pendulum swimmer hopper half-cheetah walker2d ant \
    --seeds 5 --first-seed 100 --parallel 1 --out results/references/runs --no-progress \
    -- --workers 1 &
# The six tasks: abs, mpd and ars, seeds 100-104, each task's budget, cheap tasks first.
$BPS sweep --methods abs mpd ars --tasks inverted-pendulum swimmer hopper half-cheetah walker2d ant \
    --seeds 5 --first-seed 100 --parallel 2 --out results/paper/runs --no-progress -- --workers 1
# Every task but Walker2d measures centers only (results/decisions/2026-12-25-measurement.md):
# two seeds of each method measured screened show how far that moves the numbers.
$BPS sweep --methods abs mpd ars --tasks inverted-pendulum swimmer hopper half-cheetah ant \
    --seeds 2 --first-seed 100 --parallel 2 --out results/paper/screened --no-progress \
    -- --workers 1 --eval-candidates screened
# The Fig. 4 ablation on HalfCheetah, 3 seeds.
$BPS sweep --methods abs-paper abs-single abs-average abs-softmax abs-average-reset \
    --tasks half-cheetah --seeds 3 --first-seed 100 --parallel 2 --out results/paper/ablation \
    --no-progress -- --workers 1
wait
