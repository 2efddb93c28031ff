"""The baseline a user would otherwise reach for: brax's own ``ppo.train``,
one morphology after another.

Only the benchmarks and the baseline comparison use this. It runs brax's
training loop unchanged with our env, networks and hyper-parameters (the
mapping is in :func:`brax_kwargs`). brax 0.14.2 calls
``jax.device_put_replicated``, which jax 0.10 removed; :func:`_replicated`
provides it from ``jax.device_put`` while the baseline runs, and puts the
original state back afterwards.
"""

from __future__ import annotations

import contextlib
import functools
import time

import jax
import jax.numpy as jnp

from spacemod_mjx import ppo
from spacemod_mjx.config import PPOConfig


@contextlib.contextmanager
def _replicated():
    had = hasattr(jax, "device_put_replicated")
    if not had:
        def device_put_replicated(x, devices):
            stack = lambda a: jnp.stack([jnp.asarray(a)] * len(devices))
            return jax.device_put(jax.tree_util.tree_map(stack, x), devices[0])
        jax.device_put_replicated = device_put_replicated
    try:
        yield
    finally:
        if not had:
            del jax.device_put_replicated


def brax_kwargs(cfg: PPOConfig, episode_steps: int) -> dict:
    """Keyword arguments of brax's ppo.train that reproduce ``cfg``.

    brax collects batch_size x num_minibatches unrolls of unroll_length per
    update; ours collects num_envs unrolls and cuts them into num_minibatches,
    so batch_size = num_envs / num_minibatches gives the same 2,048 steps and
    minibatches of 512.
    """
    if cfg.learning_rate_end is not None:
        raise ValueError("brax's ppo.train has no linear learning-rate decay: "
                         "compare with learning_rate_end None")
    return dict(
        num_timesteps=cfg.num_updates * cfg.steps_per_update, num_envs=cfg.num_envs,
        episode_length=episode_steps, unroll_length=cfg.unroll_length,
        batch_size=cfg.num_envs // cfg.num_minibatches, num_minibatches=cfg.num_minibatches,
        num_updates_per_batch=cfg.num_epochs, learning_rate=cfg.learning_rate,
        entropy_cost=cfg.entropy_cost, discounting=cfg.discounting, gae_lambda=cfg.gae_lambda,
        clipping_epsilon=cfg.clipping_epsilon, vf_loss_coefficient=cfg.vf_coefficient,
        reward_scaling=cfg.reward_scaling, max_grad_norm=cfg.max_grad_norm,
        normalize_observations=True, normalize_advantage=True,
        network_factory=functools.partial(_networks, cfg),
    )


def _networks(cfg, observation_size, action_size, preprocess_observations_fn=None, **_):
    return ppo.make_networks(cfg, observation_size, action_size, preprocess_observations_fn)


def train(env, cfg: PPOConfig, seed: int, num_evals: int = 2, progress=None, on_params=None,
          run_evals: bool = True):
    """Train one body's env with brax's ppo.train.

    ``on_params(env_steps, normalizer, policy_params)`` is called at each of
    the ``num_evals`` evaluation points; ``run_evals=False`` skips brax's own
    evaluation rollouts (the metrics are then its training metrics).

    Returns (act(obs) -> action, the deterministic policy; wall seconds;
    [(env steps, brax metrics)] at each evaluation point).
    """
    from brax.training.agents.ppo import train as brax_ppo

    curve = []

    def record(step, metrics):
        curve.append((int(step), {k: float(v) for k, v in metrics.items()}))
        if progress:
            progress(step, metrics)

    t0 = time.perf_counter()
    with _replicated():
        make_policy, params, _ = brax_ppo.train(
            environment=env, seed=seed, num_evals=num_evals, progress_fn=record, run_evals=run_evals,
            policy_params_fn=(lambda step, _, p: on_params(int(step), p[0], p[1])) if on_params else
            (lambda *_: None),
            **brax_kwargs(cfg, env.task.episode_steps))
    wall = time.perf_counter() - t0
    policy = make_policy(params, deterministic=True)
    return jax.jit(lambda obs: policy(obs, None)[0]), wall, curve

