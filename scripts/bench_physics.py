"""Physics throughput: random-action rollouts of P random bodies x N envs.

    python scripts/bench_physics.py --population 16 --envs 2048 --steps 20
    python scripts/bench_physics.py --population 4 --envs 64 --steps 20 --set burn_substeps=5

``--set FIELD=VALUE`` (repeatable) changes a field of PhysicsConfig, to see
what one part of the step costs. VALUE is JSON (``5``, ``0.5``, ``false``,
``null``), checked like the ``--physics '{...}'`` of the other scripts.
"""

import argparse
import json

from spacemod_mjx.benchmarks import env_throughput, physics_config


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--population", type=int, default=16)
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--steps", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    a = p.parse_args()
    print(json.dumps(env_throughput(a.population, a.envs, a.steps, a.seed, a.repeats, phys=physics_config(a.set))))
