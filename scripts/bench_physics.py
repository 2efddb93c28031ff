"""Physics throughput: random-action rollouts of P random bodies x N envs.

    python scripts/bench_physics.py --population 16 --envs 2048 --steps 20
"""

import argparse
import json

from spacemod_mjx.benchmarks import env_throughput

if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--population", type=int, default=16)
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--steps", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeats", type=int, default=2)
    a = p.parse_args()
    print(json.dumps(env_throughput(a.population, a.envs, a.steps, a.seed, a.repeats)))
