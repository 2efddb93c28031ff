"""Compiling a jitted function's program on a background thread.

XLA compiles in C++ with Python's lock released, so a program compiled on
another thread overlaps whatever the main thread does meanwhile. The trainer
compiles its chunk program, the largest it has, while the main thread
traces, compiles and runs the population's init; an evolution on an
accelerator compiles its breeding programs while generation 0 trains. :func:`start` begins such a
compilation, or finds the one begun for the same function and shapes, and
returns a callable that runs through it; :func:`call` runs a function that
way.

The shapes given to :func:`start` must carry the placement the real
arguments will have (``jax.ShapeDtypeStruct(..., sharding=...)``): a
committed array lowers with its sharding written into the program, so
shapes without it would make another program than jit does for the same
call, and miss the on-disk cache too.
"""

from __future__ import annotations

import os
import threading
from typing import Any, Callable

import jax
import numpy as np

ENV = "SPACEMOD_COMPILE_AHEAD"


def turned_off() -> bool:
    """Whether ``$SPACEMOD_COMPILE_AHEAD`` says to compile each program where
    it is first called instead (to time the two against each other, or to
    rule the thread out)."""
    return os.environ.get(ENV, "").lower() in ("off", "0", "none", "false")


KEPT = 16
"""Programs kept, the oldest dropped first: a run uses a handful, one per
function and shape."""

_STARTED: dict = {}     # (fn, signature) -> Ahead


def signature(args) -> tuple:
    """What a compiled program fixes about its arguments: their tree, and
    each leaf's shape, dtype and weak type. Arrays and ``jax.ShapeDtypeStruct``
    of the same avals give the same signature."""
    leaves, tree = jax.tree_util.tree_flatten(args)
    return tree, tuple((x.shape, x.dtype, x.weak_type) if hasattr(x, "weak_type")
                       else (type(x), np.shape(x), getattr(x, "dtype", None)) for x in leaves)


class Ahead:
    """``fn`` compiled for ``args`` on a daemon thread. Calling it with
    arguments of that signature waits for the program and runs it; where the
    compilation failed, or the arguments differ, it calls ``fn``, which then
    compiles (or raises) as it would have without this."""

    def __init__(self, fn: Callable, args: tuple):
        self.fn = fn
        self._program = None
        self._ready = threading.Event()
        # A daemon: a run stopped before it needs the program exits without
        # waiting for its compilation.
        threading.Thread(target=self._compile, args=args, name="compile-ahead", daemon=True).start()

    def _compile(self, *args):
        try:
            self._program = self.fn.lower(*args).compile()
        except Exception:   # noqa: BLE001  (the plain call compiles again and raises it where it belongs)
            self._program = None
        finally:
            self._ready.set()

    def __call__(self, *args):
        self._ready.wait()
        if self._program is not None:
            try:
                return self._program(*args)
            except TypeError:   # arguments of another signature than the program's
                pass
        return self.fn(*args)


def start(fn: Callable, *args: Any) -> Ahead:
    """``fn`` (a ``jax.jit`` function) compiled for ``args`` (arrays or
    ``jax.ShapeDtypeStruct``) on another thread: begun now, unless that
    program is compiled or under way already, in which case that one is
    returned. Turned off (:func:`turned_off`), it is ``fn`` itself."""
    if turned_off():
        return fn
    key = (fn, signature(args))
    if key not in _STARTED:
        while len(_STARTED) >= KEPT:
            _STARTED.pop(next(iter(_STARTED)))
        _STARTED[key] = Ahead(fn, args)
    return _STARTED[key]


def call(fn: Callable, *args: Any):
    """``fn(*args)`` through :func:`start`'s program for these arguments:
    the one compiled ahead where there is one, else compiled now."""
    return start(fn, *args)(*args)


def placed(tree, sharding=None):
    """``tree``'s leaves as ``jax.ShapeDtypeStruct`` placed by ``sharding``
    (what :func:`start` needs for arrays not made yet); None: on the default
    device, where a jit function's outputs land."""
    sharding = sharding or jax.sharding.SingleDeviceSharding(jax.devices()[0])
    return jax.tree_util.tree_map(
        lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, weak_type=getattr(x, "weak_type", False),
                                       sharding=sharding), tree)
