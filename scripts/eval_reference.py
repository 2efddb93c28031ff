"""Success rate and fuel of the hand-made pursuit laws (spacemod_mjx.reference).

    python scripts/eval_reference.py --episodes 256 --out results/reference_controller.json

Runs each law on the paper's Fig. 1 body and the six-thruster body (or the
genome files given with --genomes), on FEEnv and MEEnv, in rigid and paper
dynamics (or those given with --envs and --dynamics), and prints a Markdown
table.
"""

import argparse
import json
import time
from pathlib import Path

from spacemod_mjx import genome_json, reference
from spacemod_mjx.config import DYNAMICS, PhysicsConfig
from spacemod_mjx.envs import pursuit
from spacemod_mjx.io import atomic_write_text

ROOT = Path(__file__).resolve().parents[1]
BODIES = (ROOT / "assets/genomes/paper_fig1.json", ROOT / "assets/genomes/six_thrusters.json")

if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=64)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--guidance", nargs="+", default=list(reference.GUIDANCE), choices=reference.GUIDANCE)
    p.add_argument("--genomes", nargs="+", type=Path, default=list(BODIES), help="bodies, named by file stem")
    p.add_argument("--envs", nargs="+", default=["feenv", "meenv"], choices=list(pursuit.ENVS))
    p.add_argument("--dynamics", nargs="+", default=list(DYNAMICS), choices=DYNAMICS)
    p.add_argument("--out", type=Path, default=None)
    a = p.parse_args()
    try:
        bodies = {path.stem: genome_json.load(path) for path in a.genomes}
    except genome_json.GenomeError as e:
        p.error(str(e))
    rows = []
    print("| law | body | env | dynamics | success | fuel used (kg, mean) | tank (kg) | mean time to success (s) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for law in a.guidance:
        for body, g in bodies.items():
            for env_name in a.envs:
                for mode in a.dynamics:
                    start = time.perf_counter()
                    env = pursuit.for_genome(env_name, g, phys=PhysicsConfig(dynamics=mode))
                    r = reference.evaluate(env, a.episodes, a.seed, reference.ReferenceConfig(guidance=law))
                    r.update(law=law, body=body, env=env_name, dynamics=mode, seconds=time.perf_counter() - start)
                    rows.append(r)
                    t = r["mean_capture_time"]
                    print(f"| {law} | {body} | {env_name} | {mode} | {r['success_rate']:.0%} | {r['mean_fuel_used']:.2f} "
                          f"| {r['tank_kg']:.2f} | {'-' if t is None else f'{t:.0f}'} |", flush=True)
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        command = " ".join(["python scripts/eval_reference.py", "--episodes", str(a.episodes), "--seed", str(a.seed),
                            "--guidance", *a.guidance, "--envs", *a.envs, "--dynamics", *a.dynamics]
                           + ([] if tuple(a.genomes) == BODIES else ["--genomes", *map(str, a.genomes)]))
        atomic_write_text(a.out, json.dumps({"command": command, "rows": rows}, indent=1))
