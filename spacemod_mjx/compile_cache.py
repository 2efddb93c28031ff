"""The on-disk cache of compiled programs that the command line turns on.

A population trainer takes 30-100 s to compile on a GPU and minutes on a small
CPU, and every process pays it again: a resumed evolution, a second sweep of
the same preset. JAX can keep the compiled executables on disk,
keyed by the program, its shapes, the backend and the JAX version, so a stale
entry is never used; it only goes unused. The command line turns it on for the
process (``spacemod ...``); the library leaves JAX's settings alone, so a
program that imports it keeps its own.

The folder is, first found: ``$JAX_COMPILATION_CACHE_DIR`` (JAX's own setting,
left as it is), ``$SPACEMOD_COMPILE_CACHE``, or ``$XDG_CACHE_HOME/spacemod_mjx/xla``
(``~/.cache/spacemod_mjx/xla``). ``SPACEMOD_COMPILE_CACHE=off`` turns it off.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax

ENV = "SPACEMOD_COMPILE_CACHE"
# Every program is kept, however fast it compiles (JAX's own default keeps
# only those over 1 s). Besides its few large trainers, a run compiles about
# 85 small programs (key handling, genome and metric functions, stacking),
# each quick alone. Keeping them too took `spacemod evolve --preset smoke
# --generations 0`, run a second time with another seed, from 25.9 to 19.6 s
# on a 2-core CPU, for 0.4 MB more of disk.
MIN_COMPILE_SECONDS = 0.0


def turned_off() -> bool:
    """Whether ``$SPACEMOD_COMPILE_CACHE`` says not to keep compiled programs."""
    return os.environ.get(ENV, "").lower() in ("off", "0", "none", "false")


def default_dir() -> Path | None:
    """Where the command line keeps compiled programs; None: nowhere."""
    if turned_off():
        return None
    own = os.environ.get(ENV, "")
    if own:
        return Path(own).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "spacemod_mjx" / "xla"


def enable(path: Path | None = None) -> Path | None:
    """Turn on the disk cache in this process, before its first compilation.

    path: the folder (None: :func:`default_dir`). JAX's own
    ``JAX_COMPILATION_CACHE_DIR``, where set, wins. Returns the folder in use,
    or None where the cache stays off (turned off, or the folder cannot be
    made: a cache is an optimisation, never a reason to fail a run).
    """
    if os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        # JAX reads its variable when it is imported; set later, it is applied here.
        path = Path(os.environ["JAX_COMPILATION_CACHE_DIR"])
    elif path is None:
        path = default_dir()
    if path is None:
        return None
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    return path
