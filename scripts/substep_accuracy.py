"""The physics reference checks at other substep counts: what bounds the substeps.

    python scripts/substep_accuracy.py --substeps 20:45 10:15 5:9 5:5
    python scripts/substep_accuracy.py --substeps 20:45 5:9 5:5 --wheel-law-step rotation

For each BURN:COAST pair it reruns, with the bodies and runners of
tests/test_physics.py: one orbit with zero thrust against float64 two-body
propagation (worst of pursuer and evader, three bodies); five full burns of
the symmetric cross (attitude error and rate, inertial target); the lopsided
lever (its spin and delivered impulse); and one orbit of burns holding the
turning LVLH attitude (worst error). Prints one line per pair.
``--wheel-law-step`` is PhysicsConfig.wheel_law_step.
"""

import argparse
import dataclasses
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import numpy as np  # noqa: E402

import test_physics as T  # noqa: E402
from spacemod_mjx import attitude, scenario  # noqa: E402


def check(burn: int, coast: int, wheel_law_step: str) -> dict:
    fields = dict(burn_substeps=burn, coast_substeps=coast, wheel_law_step=wheel_law_step)
    inertial, lvlh = dataclasses.replace(T.PHYS, **fields), dataclasses.replace(T.LVLH, **fields)
    _, rec = T.run(inertial, np.tile([1.0, 1.0, 0.0], (5, 1)))
    cross = max(float(np.linalg.norm(np.asarray(attitude.attitude_error(q, scenario.IDENTITY)))) for q in rec.q[1])
    cross_rate = float(rec.max_rate[1].max())
    _, rec = T.run(inertial, np.tile([-1.0, 0.0, 0.0], (5, 1)))
    lever_rate, lever_impulse = float(rec.max_rate[2].max()), float(rec.impulse[2, 1])
    _, held = T.lvlh_orbit_of_burns(lvlh)
    return {"burn_substeps": burn, "coast_substeps": coast, "orbit_error_m": T.one_orbit_error(inertial),
            "cross_attitude_error_rad": cross, "cross_max_rate": cross_rate, "lever_max_rate": lever_rate,
            "lever_impulse_first_burn": lever_impulse, "lvlh_worst_attitude_error_rad": held}


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--substeps", nargs="+", default=["20:45", "10:15", "5:9", "5:5"], metavar="BURN:COAST")
    p.add_argument("--wheel-law-step", default="substep", choices=["substep", "rotation"])
    a = p.parse_args()
    for pair in a.substeps:
        burn, coast = (int(x) for x in pair.split(":"))
        t0 = time.perf_counter()
        r = check(burn, coast, a.wheel_law_step)
        print(f"{a.wheel_law_step}, burn {burn} coast {coast}: orbit {r['orbit_error_m']:.3f} m; cross error "
              f"{r['cross_attitude_error_rad']:.1e} rad, rate {r['cross_max_rate']:.1e} rad/s; lever "
              f"{r['lever_max_rate']:.2f} rad/s, {r['lever_impulse_first_burn']:.0f} N s; LVLH hold worst "
              f"{r['lvlh_worst_attitude_error_rad']:.1e} rad ({time.perf_counter() - t0:.0f} s)", flush=True)
