"""Products of small vectors and matrices, written per component.

The physics is a long chain of 3- and 4-vector arithmetic, batched over
environments. Written with ``jnp.sum``, ``jnp.linalg.norm`` or ``@``, each
product is a reduction or a dot_general over a tiny minor axis, which a GPU
compiler may emit as a kernel of its own, or as a library call at TF32
precision, breaking the fused chain around it; on a GPU the step is bound by
how many kernels run one after another, not by arithmetic. Written as
slices, products and additions, the same arithmetic fuses with its
neighbours. The CPU is the opposite case (see :func:`total`).
"""

from __future__ import annotations

import jax.numpy as jnp

from spacemod_mjx import loops


def total(x):
    """Sum over the last axis: [..., n] -> [...]. In order, component by
    component, where the loops are unrolled (``loops.unrolled``); a reduce on
    the CPU, whose compiler would otherwise copy each product's inputs into
    every component's use (2x slower there, measured on the physics step)."""
    if not loops.unrolled():
        return jnp.sum(x, axis=-1)
    out = x[..., 0]
    for i in range(1, x.shape[-1]):
        out = out + x[..., i]
    return out


def dot(a, b):
    """Sum over the last axis of a * b (broadcast): [..., n] x [..., n] -> [...]."""
    return total(a * b)


def norm(v):
    """Euclidean length over the last axis: [..., n] -> [...]."""
    return jnp.sqrt(dot(v, v))


def mv(m, v):
    """Matrix [..., k, n] times vector [n] -> [..., k].

    Also not ``@`` because on a GPU XLA may run a float32 dot at TF32
    precision (about 1e-3 relative), which would blur every rotation.
    """
    return dot(m, v)
