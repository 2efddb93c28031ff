#!/usr/bin/env bash
# The paper's experiments at full scale (sections 4.2 and 4.3), then results/.
#
#     bash scripts/reproduce_paper.sh [RUNS] [GENERATIONS] [OUT]
#
# RUNS (default runs/paper) gets two sweeps of the paper preset:
#   RUNS/sweep-meenv  EGA, GA+PPO and Random+PPO on MEEnv, seeds 0 1 2 (section 4.3;
#                     its EGA runs are also section 4.2's MEEnv experiment)
#   RUNS/sweep-feenv  EGA on FEEnv, seeds 0 1 2 (section 4.2)
# and scripts/publish_reproduction.py then writes OUT (default results/):
# summary.json, comparison.md and the figures. PRESET=smoke runs the same
# steps at the smoke scale, to check them in minutes on a CPU.
#
# Every step resumes: if the script is stopped (a time limit, a crash), run
# it again and each sweep continues from its last finished generation.
# GENERATIONS (default 50, the paper's) may be given lower to stop early and
# raised on a later call, which extends the finished sweeps. To continue or
# publish on another machine, move `spacemod pack RUNS/sweep-X COPY` copies
# (about 1-2 MB a paper-scale run instead of some 80) and give their parent
# folder as RUNS.
# One GPU: about 30 min for the MEEnv sweep on an H200 (BENCHMARKS.md), and
# a third of that for FEEnv.
set -euo pipefail

runs=${1:-runs/paper}
generations=${2:-50}
out=${3:-results}
preset=${PRESET:-paper}
seeds=(0 1 2)

sweep() {  # sweep NAME ENV ALGO...
    local dir=$runs/$1 env=$2
    shift 2
    if [[ -f $dir/sweep.json ]]; then
        spacemod sweep --resume "$dir" --generations "$generations"
    else
        spacemod sweep --preset "$preset" --env "$env" --algos "$@" --seeds "${seeds[@]}" \
            --generations "$generations" --out "$dir"
    fi
}

mkdir -p "$runs"
sweep sweep-meenv meenv ega ga random
sweep sweep-feenv feenv ega
python scripts/publish_reproduction.py "$runs/sweep-feenv" "$runs/sweep-meenv" --out "$out"
