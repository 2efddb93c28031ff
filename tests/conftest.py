"""Shared fixtures. Compiled functions are cached per config so that every test
reuses one executable per shape (JAX compiles each new shape once)."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import spacemod_mjx  # noqa: F401  (sets XLA_FLAGS before JAX starts its backend)
import jax
import pytest

from spacemod_mjx import compile_cache
from spacemod_mjx import operators as O
from spacemod_mjx.config import GenomeConfig

ROOT = Path(__file__).resolve().parents[1]
GENOMES = ROOT / "assets" / "genomes"
POP = 16  # population size used by every batched test

# One on-disk cache of compiled programs for the session, shared by the tests
# in this process and by the processes they start (a killed and resumed
# evolution, the processes of a cluster run), which would otherwise compile
# the same programs afresh. JAX's own variable, so that scripts which use the
# library without the command line share it too. A fresh folder, so that no
# test depends on an earlier session; SPACEMOD_COMPILE_CACHE=off turns it off.
# Parallel workers (pytest -n) inherit the variable, so they use the folder
# their controller made and a program compiled by one worker is read by the
# others; the controller, which made it, removes it.
_WORKER = "PYTEST_XDIST_WORKER" in os.environ
if compile_cache.turned_off():
    _CACHE = None
elif _WORKER and os.environ.get("JAX_COMPILATION_CACHE_DIR"):
    _CACHE = os.environ["JAX_COMPILATION_CACHE_DIR"]
    compile_cache.enable()
else:
    _CACHE = tempfile.mkdtemp(prefix="spacemod-test-xla-")
    os.environ["JAX_COMPILATION_CACHE_DIR"] = _CACHE
    compile_cache.enable()


def pytest_sessionfinish(session, exitstatus):
    if _CACHE is not None and not _WORKER:
        shutil.rmtree(_CACHE, ignore_errors=True)


def random_population(seed: int, cfg: GenomeConfig = GenomeConfig(), lo: int = 2, hi: int | None = None):
    hi = cfg.max_modules if hi is None else hi
    k1, k2 = jax.random.split(jax.random.PRNGKey(seed))
    ns = jax.random.randint(k2, (POP,), lo, hi + 1)
    pop, ok = O.random_genomes(jax.random.split(k1, POP), ns, cfg)
    return pop, ok, ns


def member(pop, i):
    return jax.tree_util.tree_map(lambda x: x[i], pop)


def load_script(name: str):
    """scripts/<name>.py imported as a module (the scripts are no package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def fig1_path():
    return GENOMES / "paper_fig1.json"
