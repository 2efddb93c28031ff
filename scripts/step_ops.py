"""Count the operations of one control step as a GPU would compile it.

    python scripts/step_ops.py

Traces ``physics.control_step`` for two random bodies with the inner loops
unrolled (``loops.unrolled`` forced on, as on a GPU), and prints how many of
the emitted operations are of the kinds that can end a fused kernel
(reductions, dot products, scatters, gathers), before XLA's own passes. It
needs no GPU: the count is of the program, not of a run, and it does not
depend on the batch.
"""

import collections
import json
import re

import jax
import jax.numpy as jnp

from spacemod_mjx import benchmarks, loops, physics, scenario
from spacemod_mjx.config import PhysicsConfig

KINDS = ("reduce", "dot", "scatter", "gather", "sine", "cosine")


def step_ops(phys: PhysicsConfig = PhysicsConfig()) -> dict:
    loops.unrolled = lambda: True
    _, model, in_axes, bodies = benchmarks.build(2, 0, phys)
    start = jax.vmap(lambda k, m: scenario.initial_state(k, m, phys), in_axes=(0, in_axes))
    state = jax.jit(start)(jax.random.split(jax.random.PRNGKey(0), 2), model)
    step = jax.vmap(lambda b, s, d: physics.control_step(b, phys, True, s, d))
    text = jax.jit(step).lower(bodies, state, jnp.zeros((2, 3))).as_text(dialect="hlo")
    ops = collections.Counter(re.findall(r"= \S+ ([a-z][\w-]*)\(", text))
    return {"operations": sum(ops.values()), **{k: ops[k] for k in KINDS}}


if __name__ == "__main__":
    print(json.dumps(step_ops()))
