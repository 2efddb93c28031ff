#!/usr/bin/env bash
# The paper's experiments at full scale (sections 4.2 and 4.3), then results/.
#
#     bash scripts/reproduce_paper.sh [RUNS] [GENERATIONS] [OUT]
#
# RUNS (default runs/paper) gets one sweep group of the paper preset, both
# environments trained in one program per generation:
#   RUNS/meenv  EGA, GA+PPO and Random+PPO on MEEnv, seeds 0 1 2 (section 4.3;
#               its EGA runs are also section 4.2's MEEnv experiment)
#   RUNS/feenv  EGA on FEEnv, seeds 0 1 2 (section 4.2)
# and scripts/publish_reproduction.py then writes OUT (default results/):
# summary.json, comparison.md and the figures. PRESET=smoke runs the same
# steps at the smoke scale, to check them in minutes on a CPU. FLAGS adds
# options to a new group's `spacemod sweep` (a resumed group keeps its own),
# for example FLAGS="--task.base-law coast --ppo.init-noise-std 0.03
# --ppo.learning-rate 1e-4 --ppo.total-steps 100000" trains every body as a
# residual over the coast law, on an eighth of the steps (docs/learning.md).
#
# Every step resumes: if the script is stopped (a time limit, a crash), run
# it again and the group continues from its last finished generation.
# TIME_LIMIT=SECONDS (a batch job's limit) stops the sweep before a
# generation that would end later, with exit status 75 and nothing published
# yet; the next call goes on.
# GENERATIONS (default 50, the paper's) may be given lower to stop early and
# raised on a later call, which extends the finished group. To continue or
# publish on another machine, move a `spacemod pack RUNS COPY` copy (about
# 1-2 MB a paper-scale run instead of some 80) and give it as RUNS.
# One GPU: on an H100 the group (192 bodies a generation) takes about
# 31 min: generation 0, which compiles, about 110 s, then 34-36 s a
# generation (31 s of training, 1 s compiling the bodies' models on the
# host, 1.4 s writing policies; each run's timings.jsonl). At the old split
# of 256 envs x 8 steps it took 36 min on an H200. A resumed group compiles
# again in its first generation, 80-110 s more than a steady one.
set -euo pipefail

runs=${1:-runs/paper}
generations=${2:-50}
out=${3:-results}
preset=${PRESET:-paper}
read -r -a flags <<< "${FLAGS:-}"
limit=(${TIME_LIMIT:+--time-limit "$TIME_LIMIT"})

if [[ -f $runs/sweep.json ]]; then
    spacemod sweep --resume "$runs" --generations "$generations" "${limit[@]}"
else
    spacemod sweep --preset "$preset" --env meenv --algos ega ga random --also feenv:ega --seeds 0 1 2 \
        --generations "$generations" --out "$runs" "${limit[@]}" "${flags[@]}"
fi
# MEEnv's best EGA body gets a policy trained four times as long as the
# sweep's, whose policy is one 800k-step draw: 16 trainings from scratch,
# the one of the highest training F kept, each flown on 256 fresh episodes
# (`spacemod retrain`, docs/evolution.md; about 2 min on one GPU, not
# bounded by TIME_LIMIT). Done once; publishing copies it beside the body.
best=$(python -c 'import json, sys; print(json.load(open(sys.argv[1]))["meenv"]["ega"]["best_run"])' \
    "$runs/meenv/summary.json")
if [[ ! -f $runs/meenv/$best/retrained/trainings.json ]]; then
    spacemod retrain "$runs/meenv/$best"
fi
# The trajectory figure (the paper's Fig. 8 shows captures) flies the first
# of episode seeds 0-15 in which each final best body captures; its title
# names the seed and says it was chosen so.
python scripts/publish_reproduction.py "$runs/feenv" "$runs/meenv" --out "$out" --capturing 16
