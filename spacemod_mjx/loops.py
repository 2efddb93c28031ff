"""How the physics' inner loops are compiled, which depends on the backend.

On a GPU each iteration of a compiled loop costs a fixed 10-20 us (its kernel
launches and the trip-count check), however many environments it carries. With
every loop rolled, one control step runs about 4,000 iterations (the attitude
splitting inside the rotation substeps inside the physics substeps) and costs
55-70 ms whether it steps 64 environments or 32,768. Unrolled, the same
arithmetic fuses into a few kernels per iteration of the outer loops that stay.

On a CPU the opposite holds: the time goes into arithmetic, and XLA's CPU
fusion duplicates work inside a long unrolled body (the five-rotation split
unrolled ran 1.7x slower there, the whole rotation substep loop 20x). So the
loops stay rolled on CPU, and CPU numbers are unchanged by this module.
"""

from __future__ import annotations

import jax


def unrolled() -> bool:
    """True where the inner loops are unrolled: every backend but the CPU.
    Decided when a function is traced, for the backend it is compiled for."""
    return jax.default_backend() != "cpu"


def scan(f, init, xs=None, length=None, unroll: int | bool = True):
    """``jax.lax.scan`` rolled on CPU and unrolled by ``unroll`` elsewhere."""
    return jax.lax.scan(f, init, xs, length=length, unroll=unroll if unrolled() else 1)
