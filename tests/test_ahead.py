"""Compiling on another thread (spacemod_mjx/ahead.py), on tiny programs."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from spacemod_mjx import ahead


@pytest.fixture(autouse=True)
def fresh(monkeypatch):
    monkeypatch.setattr(ahead, "_STARTED", {})
    monkeypatch.delenv(ahead.ENV, raising=False)


def test_a_program_compiled_from_shapes_is_the_one_the_call_runs():
    fn = jax.jit(lambda x, y: (x * 2 + y).sum(axis=0))
    x, y = jnp.arange(6.0).reshape(3, 2), jnp.ones(2)
    program = ahead.start(fn, ahead.placed(jax.eval_shape(lambda: x)), y)
    assert ahead.signature((x, y)) == ahead.signature((jax.ShapeDtypeStruct((3, 2), jnp.float32), y))
    assert ahead.start(fn, x, y) is program          # the same shapes find the same program
    np.testing.assert_array_equal(program(x, y), fn.__wrapped__(x, y))
    np.testing.assert_array_equal(ahead.call(fn, x, y), fn.__wrapped__(x, y))
    assert fn._cache_size() == 0                     # jit never compiled its own
    # Arguments of another signature run through jit instead.
    np.testing.assert_array_equal(program(jnp.ones((4, 2)), y), [12.0, 12.0])
    assert fn._cache_size() == 1


def test_a_failed_compilation_raises_where_the_call_is():
    fn = jax.jit(lambda x: x @ x)                    # [3] @ [3] is fine, [2, 3] @ [2, 3] is not
    program = ahead.start(fn, jnp.ones((2, 3)))
    with pytest.raises(TypeError, match="dot_general"):
        program(jnp.ones((2, 3)))


def test_turned_off_it_is_the_function_itself(monkeypatch):
    monkeypatch.setenv(ahead.ENV, "off")
    fn = jax.jit(lambda x: x + 1)
    assert ahead.start(fn, jnp.ones(3)) is fn and not ahead._STARTED
