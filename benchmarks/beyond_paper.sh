#!/usr/bin/env bash
# Measurements beyond the paper (docs/findings.md reports them), each a resumable `bps sweep`:
# rerunning this script after a stop goes on where it stopped. Beside the six-task campaign it
# runs at a lower priority:
#
#   nohup nice -n 15 benchmarks/beyond_paper.sh > beyond.log 2>&1 &
#
# The rule that judges common random numbers: results/decisions/2026-12-25-common-random-numbers.md.
set -uo pipefail
cd "$(dirname "$0")/.."
BPS=${BPS:-.venv/bin/bps}
V=benchmarks/variants

# A noisy world: Hopper with Gaussian action noise 0.1, 2,000 episodes, 3 seeds per method.
$BPS sweep --methods abs mpd ars --tasks hopper --seeds 3 --first-seed 0 --parallel 1 \
    --out results/noise/runs --no-progress -- --episodes 2000 --env.action-noise 0.1 --workers 1
# Common random numbers, off and on, at the paper's budgets: development seeds, then fresh ones.
for first in 0 105; do
    $BPS sweep --methods mpd $V/mpd-crn.toml abs $V/abs-crn.toml --tasks swimmer hopper \
        --seeds 5 --first-seed $first --parallel 1 --out results/crn/runs --no-progress \
        -- --workers 1
done
# A hidden layer of 16 tanh units (--policy.hidden 16) at the paper's budgets, on the six-task
# campaign's first three seeds: its linear counterparts are results/paper/runs, seeds 100-102
# (the same budgets and measurement). The two folders hold runs of the same method names, so
# report them apart (`bps report results/mlp/runs`) and pair the seeds.
$BPS sweep --methods abs mpd ars --tasks swimmer hopper --seeds 3 --first-seed 100 --parallel 1 \
    --out results/mlp/runs --no-progress -- --policy.hidden 16 --workers 1
# The deep-RL references under the same protocol (extra: deeprl): Hopper 1,000 episodes, 3 seeds;
# Swimmer 1,000 episodes, 1 seed (docs/references.md gives their cost: hours per run here).
$BPS sweep --methods sac td3 --tasks hopper --seeds 3 --first-seed 100 --parallel 1 \
    --out results/references/runs --no-progress -- --episodes 1000 --workers 1
$BPS sweep --methods sac td3 --tasks swimmer --seeds 1 --first-seed 100 --parallel 1 \
    --out results/references/runs --no-progress -- --episodes 1000 --workers 1
