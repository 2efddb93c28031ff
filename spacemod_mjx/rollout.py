"""Fixed-length open-loop or policy rollouts, and their trajectories in ECI.

``spacemod simulate`` runs exactly N control intervals with no episode
termination and writes what happened, reconstructed on the host in float64
Earth-centred inertial coordinates.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from spacemod_mjx import orbit, physics
from spacemod_mjx.config import PhysicsConfig

Policy = Callable[[jax.Array, physics.SimState], jax.Array]
"""(key, state) -> demand [3] in [-1, 1]."""


def zero_policy(key, state):
    return jnp.zeros(3)


def random_policy(key, state):
    return jax.random.uniform(key, (3,), minval=-1.0, maxval=1.0)


POLICIES = {"zero": zero_policy, "random": random_policy}


@struct.dataclass
class Record:
    """One row per control interval boundary (leading axis N+1 once stacked)."""

    steps: jax.Array
    pursuer: orbit.RelState
    evader: orbit.RelState
    q: jax.Array
    w: jax.Array
    impulse: jax.Array
    max_rate: jax.Array   # largest body rate during the interval that ended here (0 in row 0)


def _record(s: physics.SimState, max_rate=0.0) -> Record:
    return Record(s.steps, s.pursuer, s.evader, s.q, s.w, s.impulse, jnp.asarray(max_rate, jnp.float32))


def rollout(key, body, phys: PhysicsConfig, fleeing: bool, state: physics.SimState,
            policy: Policy, n: int):
    """Run n control intervals. Returns (final state, Record stacked to [n+1, ...])."""
    def one(state, k):
        state, info = physics.control_step(body, phys, fleeing, state, policy(k, state))
        return state, _record(state, info.max_rate)

    final, rows = jax.lax.scan(one, state, jax.random.split(key, n))
    first = jax.tree_util.tree_map(lambda x: x[None], _record(state))
    return final, jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), first, rows)


def env_rollout(key, env, policy: Policy, n: int):
    """Run n steps of a PursuitEnv from a fresh reset, through episode ends.

    Returns (first brax State, Record [n+1, ...], metrics {name: [n]}).
    """
    k0, k1 = jax.random.split(key)
    first = env.reset(k0)

    def one(state, k):
        state = env.step(state, policy(k, state.pipeline_state))
        return state, (_record(state.pipeline_state), state.metrics)

    _, (rows, metrics) = jax.lax.scan(one, first, jax.random.split(k1, n))
    head = jax.tree_util.tree_map(lambda x: x[None], _record(first.pipeline_state))
    return first, jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), head, rows), metrics


def to_eci_arrays(ref: orbit.ReferenceOrbit, rec: Record, phys: PhysicsConfig) -> dict:
    """Host float64 ECI trajectory: the arrays ``simulate`` writes."""
    rec = jax.tree_util.tree_map(np.asarray, rec)
    t = rec.steps.astype(np.float64) * phys.control_interval
    out = {k: [] for k in ("r_p", "v_p", "r_e", "v_e")}
    for i, ti in enumerate(t):
        take = lambda s: jax.tree_util.tree_map(lambda x: x[i], s)
        r_p, v_p = orbit.to_eci(ref, ti, take(rec.pursuer))
        r_e, v_e = orbit.to_eci(ref, ti, take(rec.evader))
        for k, v in zip(("r_p", "v_p", "r_e", "v_e"), (r_p, v_p, r_e, v_e)):
            out[k].append(v)
    arrays = {k: np.asarray(v, np.float64) for k, v in out.items()}
    arrays.update(
        t=t,
        q_p=rec.q.astype(np.float64),
        w_p=rec.w.astype(np.float64),
        fuel_used=rec.impulse.astype(np.float64) / (phys.specific_impulse * orbit.G0),
    )
    return arrays
