"""A short, human-readable account of one body: what ``spacemod validate`` prints."""

from __future__ import annotations

import numpy as np

from spacemod_mjx import canonical, morphology
from spacemod_mjx import genome as G
from spacemod_mjx.config import MorphologyConfig

AXES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")


def summarise(g: G.Genome, cfg: MorphologyConfig = MorphologyConfig()) -> dict:
    """Plain-Python summary of a host genome (JSON-serialisable)."""
    m = morphology.metrics(g, cfg)
    mp = morphology.mass_properties(g, cfg)
    q_plus, q_minus = np.asarray(m.q_plus), np.asarray(m.q_minus)
    thrust = {}
    for a in range(3):
        thrust[AXES[2 * a]] = float(q_plus[a] * cfg.thrust)
        thrust[AXES[2 * a + 1]] = float(q_minus[a] * cfg.thrust)
    return {
        "modules": int(np.sum(np.asarray(g.live))),
        "counts": {name: int(c) for name, c in zip(G.MODULE_TYPES, np.asarray(m.counts))},
        "mass_kg": float(mp.mass),
        "inertia_diag_kgm2": [round(float(x), 6) for x in np.diag(np.asarray(mp.inertia))],
        "thrust_N": thrust,
        "f_s": round(float(m.f_s), 6),
        "f_c": round(float(m.f_c), 6),
        "f_m": round(float(m.f_m), 6),
        "canonical_hash": canonical.canonical_hash(g),
    }


def format_text(info: dict, source: str) -> str:
    counts = ", ".join(f"{k} {v}" for k, v in info["counts"].items())
    thrust = "  ".join(f"{k} {v:g} N" for k, v in info["thrust_N"].items())
    inertia = " ".join(f"{x:.3f}" for x in info["inertia_diag_kgm2"])
    return "\n".join([
        f"{source}: valid genome, {info['modules']} modules",
        f"  modules   {counts}",
        f"  mass      {info['mass_kg']:g} kg   inertia diag {inertia} kg m^2",
        f"  thrust    {thrust}",
        f"  metrics   f_s {info['f_s']:.3f}   f_c {info['f_c']:.3f}   f_m {info['f_m']:g}",
        f"  design    {info['canonical_hash']}",
    ])
