"""Count the operations of one control step as a GPU would compile it.

    python scripts/step_ops.py

Traces ``physics.control_step`` for two random bodies with the inner loops
unrolled (as on a GPU; ``benchmarks.step_operations``), and prints how many of
the emitted operations are of the kinds that can end a fused kernel
(reductions, dot products, scatters, gathers), before XLA's own passes. It
needs no GPU: the count is of the program, not of a run, and it does not
depend on the batch.
"""

import json

from spacemod_mjx import benchmarks
from spacemod_mjx.config import PhysicsConfig

KINDS = ("reduce", "dot", "scatter", "gather", "sine", "cosine")

if __name__ == "__main__":
    phys = PhysicsConfig()
    _, model, in_axes, bodies = benchmarks.build(2, 0, phys)
    ops = benchmarks.step_operations(model, in_axes, bodies, phys)
    print(json.dumps({"operations": sum(ops.values()), **{k: ops[k] for k in KINDS}}))
