"""PPO for a whole population of morphologies in one compiled program.

Each member of a population is one body with its own policy, value network,
optimiser, observation normaliser and environments; nothing is shared (paper
section 4.1: no weight inheritance). One update of one member is a pure
function (:func:`_update`) built from brax.training pieces (``acting``,
``agents.ppo.networks`` and ``losses``, ``gradients``,
``acme.running_statistics``). A chunk of updates is a ``lax.scan`` of it, and
``jax.vmap`` runs the chunk over the population axis together with the batched
``mjx.Model``; the host loop in :func:`train` calls the compiled chunk and
prints progress between calls. Brax's own ``ppo.train`` cannot be used: it does
not vmap, and on jax >= 0.10 it calls the removed ``jax.device_put_replicated``.

Shapes: P members, N = num_envs, T = unroll_length, K = updates per chunk.

Isolation: every reduction is inside one member, so a member's numbers do not
depend on the others. A member whose rollout or update produces NaN/inf is
marked ``failed``: from then on its state is frozen (the update is masked with
``where``) and its F is NaN; the others run on unchanged.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from typing import Any, Callable, Sequence

import flax.struct
import jax
import jax.numpy as jnp
import numpy as np
import optax

from spacemod_mjx import _mjx  # noqa: F401  (before brax: brax.envs imports MJX, which prints on import)
from brax.envs.base import Env, State  # noqa: E402
from brax.training import acting, gradients
from brax.training.acme import running_statistics, specs
from brax.training.agents.ppo import losses as ppo_losses
from brax.training.agents.ppo import networks as ppo_networks

from spacemod_mjx import ahead, cluster, mjcf, physics
from spacemod_mjx.config import PPOConfig
from spacemod_mjx.envs import pursuit

RING = 100          # F is the mean return of the last RING finished episodes (paper section 3.2)
STD_MIN = 1e-2      # normaliser floor: the observations are O(1) by design, so a smaller std is noise
LAST_LAYER_SCALE = 0.01  # of the policy's orthogonal last layer at init
DIST_MIN_STD = 1e-3  # brax's NormalTanhDistribution adds this to softplus(raw std)
OBS_CLIP = 10.0     # normalised observations are clipped here, so a rare outlier cannot saturate tanh


# -- networks -----------------------------------------------------------------

def make_networks(cfg: PPOConfig, obs_size: int = pursuit.OBS_SIZE, action_size: int = 3,
                  preprocess_observations_fn=None):
    """Brax PPO networks: tanh MLPs with orthogonal initialisation (paper Table 2).

    Observations are normalised by the running statistics and clipped at
    OBS_CLIP unless another ``preprocess_observations_fn`` is given.
    """
    ortho = jax.nn.initializers.orthogonal
    preprocess = preprocess_observations_fn or (
        lambda obs, stats: running_statistics.normalize(obs, stats, OBS_CLIP))
    nets = ppo_networks.make_ppo_networks(
        obs_size, action_size,
        preprocess_observations_fn=preprocess,
        policy_hidden_layer_sizes=tuple(cfg.hidden_sizes), value_hidden_layer_sizes=tuple(cfg.hidden_sizes),
        activation=jnp.tanh, init_noise_std=cfg.init_noise_std,
        policy_network_kernel_init_fn=ortho, policy_network_kernel_init_kwargs={"scale": 2 ** 0.5},
        value_network_kernel_init_fn=ortho, value_network_kernel_init_kwargs={"scale": 2 ** 0.5},
    )
    # With the tanh-Gaussian, brax 0.14's policy network is one MLP whose last
    # layer emits both the mean and the raw std (through softplus), and it
    # ignores init_noise_std and mean_kernel_init: a fresh policy would fire
    # its thrusters near full throttle in state-dependent directions (means of
    # order 1) and empty the tank within ten steps, with a std of about 0.69.
    # So the last layer starts small (scale LAST_LAYER_SCALE), which gives
    # means near zero thrust, and its std half's bias sets init_noise_std for
    # every state. brax's own ppo.train calls this same init.
    raw_std = float(np.log(np.expm1(cfg.init_noise_std - DIST_MIN_STD)))
    base_init = nets.policy_network.init

    def init(key):
        p = base_init(key)
        layers = p["params"]
        last = max(layers, key=lambda name: int(name.rsplit("_", 1)[1]))
        kernel = layers[last]["kernel"] * LAST_LAYER_SCALE
        bias = jnp.zeros_like(layers[last]["bias"]).at[action_size:].set(raw_std)
        return {**p, "params": {**layers, last: {"kernel": kernel, "bias": bias}}}

    return dataclasses.replace(nets, policy_network=dataclasses.replace(nets.policy_network, init=init))


def init_params(key, nets, obs_size: int = pursuit.OBS_SIZE):
    """(PPONetworkParams, normaliser state) of one fresh member."""
    k_pi, k_v = jax.random.split(key)
    params = ppo_losses.PPONetworkParams(policy=nets.policy_network.init(k_pi),
                                         value=nets.value_network.init(k_v))
    norm = running_statistics.init_state(specs.Array((obs_size,), jnp.dtype("float32")))
    return params, norm


def make_optimizer(cfg: PPOConfig):
    lr = cfg.learning_rate
    if cfg.learning_rate_end is not None:
        sgd_steps = cfg.num_updates * cfg.num_epochs * cfg.num_minibatches
        lr = optax.linear_schedule(cfg.learning_rate, cfg.learning_rate_end, sgd_steps)
    return optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), optax.adam(lr))


# -- auto-reset ---------------------------------------------------------------

class AutoReset(Env):
    """Restarts an episode as soon as it ends, from a start drawn ahead of time.

    A start costs as much as an observation (its zero-effort miss is a
    60-step orbit prediction), so drawing one for every env at every step, to
    keep it only where an episode ended, made the reset a third of the
    non-physics work of a step. Instead :meth:`refresh` draws one start per
    env, kept in ``state.info`` ("start_state", "start_obs"), and the trainer
    calls it once per unroll; an episode that ends in the unroll restarts from
    its env's start. The starts have the distribution of :meth:`reset`'s;
    only an env that ends two episodes in one unroll begins both next ones
    from the same start.

    The key of the starts lives in ``state.info["reset_key"]`` and is split
    at every refresh, so the sequence of episodes is a pure function of the
    first key. ``info`` also carries what the learner needs about the step
    that just ended an episode (the restart replaces ``obs`` and
    ``pipeline_state``, not these): ``ended_return`` (the finished episode's
    undiscounted return), ``ended_success``, ``ended_fuel`` and
    ``truncation`` (time limit).
    """

    def __init__(self, env: pursuit.PursuitEnv):
        self.env = env

    observation_size = property(lambda self: self.env.observation_size)
    action_size = property(lambda self: self.env.action_size)
    backend = property(lambda self: self.env.backend)

    def reset(self, rng) -> State:
        """The first state. Its start entries hold that state itself, in
        place of a drawn start: the trainer refreshes before every unroll,
        so a start drawn here would never be used, and drawing it would trace
        and compile the env's reset a second time."""
        k_first, k_starts = jax.random.split(rng)
        s = self.env.reset(k_first)
        zero = jnp.zeros((), jnp.float32)
        # The key a drawn start would have left, so that the episodes are
        # those of a reset that draws one.
        _, k_next = jax.random.split(k_starts)
        return s.replace(info={**s.info, "reset_key": k_next, "episode_return": zero,
                               "ended_return": zero, "ended_success": zero, "ended_fuel": zero,
                               "start_state": s.pipeline_state, "start_obs": s.obs})

    def refresh(self, state: State) -> State:
        """The same state with a new start drawn for the next episode."""
        k_now, k_next = jax.random.split(state.info["reset_key"])
        # The body is the same, so its wrench is taken from the state instead
        # of from an MJX pass per actuator.
        start = self.env.reset(k_now, state.pipeline_state.wrench)
        return state.replace(info={**state.info, "reset_key": k_next,
                                   "start_state": start.pipeline_state, "start_obs": start.obs})

    def step(self, state: State, action) -> State:
        s = self.env.step(state, action)
        ret = state.info["episode_return"] + s.reward
        done = s.done > 0
        pick = lambda a, b: jax.tree_util.tree_map(lambda x, y: jnp.where(done, x, y), a, b)
        info = {**s.info, "episode_return": jnp.where(done, 0.0, ret),
                "ended_return": ret, "ended_success": s.metrics["success"], "ended_fuel": s.metrics["fuel_used"]}
        # The wrench is the body's, the same in every episode, and is left out
        # of the pick: passed through unchanged it stays loop-invariant, and
        # XLA hoists what the physics derives from it out of the rollout.
        sim = pick(state.info["start_state"], s.pipeline_state).replace(wrench=s.pipeline_state.wrench)
        return s.replace(pipeline_state=sim, obs=jnp.where(done, state.info["start_obs"], s.obs), info=info)


EXTRA_FIELDS = ("truncation", "ended_return", "ended_success", "ended_fuel")


class _Batched(Env):
    """N copies of an env as one (what ``acting.generate_unroll`` steps)."""

    def __init__(self, env: Env):
        self.env = env

    observation_size = property(lambda self: self.env.observation_size)
    action_size = property(lambda self: self.env.action_size)
    backend = property(lambda self: self.env.backend)

    def reset(self, rng):
        return jax.vmap(self.env.reset)(rng)

    def step(self, state, action):
        return jax.vmap(self.env.step)(state, action)

    def refresh(self, state):
        return jax.vmap(self.env.refresh)(state)


# -- training state -----------------------------------------------------------

@flax.struct.dataclass
class Member:
    """The whole training state of one member (leading axis P when batched).

    ring: the last RING finished episodes (:class:`Ended`, each field
    [RING]), written at ring_head; ring_count: how many were ever written
    (their means use min(ring_count, RING)).
    """

    key: jax.Array
    params: Any
    opt_state: Any
    normalizer: Any
    env_state: State         # [N]
    ring: "Ended"
    ring_head: jax.Array
    ring_count: jax.Array
    failed: jax.Array        # bool
    env_steps: jax.Array     # int32


@flax.struct.dataclass
class Curve:
    """One point of the learning curve per update (NaN where no episode ended)."""

    mean_return: jax.Array
    success_rate: jax.Array
    fuel_used: jax.Array
    episodes: jax.Array
    F: jax.Array
    loss: jax.Array


@flax.struct.dataclass
class Ended:
    """What a finished episode left: its return, whether it captured (1 or 0)
    and the fuel it used (kg). Each field has the same shape."""

    ret: jax.Array
    success: jax.Array
    fuel: jax.Array


def ended_means(m: Member) -> Ended:
    """Means over the last RING finished episodes; NaN if failed or none
    finished. Each field [] or [P].

    The success and fuel that a member reports come from the same episodes
    as its F. The last update's episodes would not do: only the few that
    ended in those unroll_length steps count, and when the time limit has
    just ended the episodes of every env that never ended early, the next
    update's endings are only those of envs that did, often by a capture
    (records of success 1.0 with F -416 came of that)."""
    filled = jnp.arange(RING) < m.ring_count[..., None]
    n = jnp.sum(filled, -1)
    mean = lambda x: jnp.where(m.failed | (n == 0), jnp.nan,
                               jnp.sum(jnp.where(filled, x, 0.0), -1) / jnp.maximum(n, 1))
    return jax.tree_util.tree_map(mean, m.ring)


def fitness(m: Member):
    """F: mean return of the last RING finished episodes; NaN if failed or none finished. [] or [P]."""
    return ended_means(m).ret


def _push_ring(ring, head, count, values, mask):
    """Append values[mask] (in order) to the ring; only the last RING of them
    can survive. ``ring`` [RING] and ``values`` (mask's shape) may be
    matching pytrees, written at the same places."""
    mask = mask.reshape(-1)
    rank = jnp.cumsum(mask) - 1                      # position among this batch's finished episodes
    n = jnp.sum(mask)
    keep = mask & (rank >= n - RING)                 # older ones would be overwritten anyway
    idx = jnp.where(keep, (head + rank) % RING, RING)   # RING is out of range: dropped
    ring = jax.tree_util.tree_map(lambda r, v: r.at[idx].set(v.reshape(-1), mode="drop"), ring, values)
    return ring, (head + n) % RING, count + n


def _finite(tree) -> jax.Array:
    leaves = [jnp.all(jnp.isfinite(x)) for x in jax.tree_util.tree_leaves(tree)
              if jnp.issubdtype(jnp.asarray(x).dtype, jnp.inexact)]
    return jnp.all(jnp.stack(leaves)) if leaves else jnp.array(True)


# -- one member ----------------------------------------------------------------

def member_fns(env: pursuit.PursuitEnv, cfg: PPOConfig) -> "MemberFns":
    """The functions of one member of a population trained on ``env``'s kind."""
    nets = make_networks(cfg, env.observation_size, env.action_size)
    make_policy = ppo_networks.make_inference_fn(nets)
    optimizer = make_optimizer(cfg)
    loss_fn = functools.partial(
        ppo_losses.compute_ppo_loss, ppo_network=nets, entropy_cost=cfg.entropy_cost,
        discounting=cfg.discounting, reward_scaling=cfg.reward_scaling, gae_lambda=cfg.gae_lambda,
        clipping_epsilon=cfg.clipping_epsilon, vf_coefficient=cfg.vf_coefficient, normalize_advantage=True)
    step_fn = gradients.gradient_update_fn(loss_fn, optimizer, pmap_axis_name=None, has_aux=True)

    def envs_for(model, body):
        return _Batched(AutoReset(env.for_training().with_morphology(model, body)))

    def init(key, model, body) -> Member:
        k_net, k_env, k_loop = jax.random.split(key, 3)
        params, norm = init_params(k_net, nets, env.observation_size)
        env_state = envs_for(model, body).reset(jax.random.split(k_env, cfg.num_envs))
        return Member(key=k_loop, params=params, opt_state=optimizer.init(params), normalizer=norm,
                      env_state=env_state, ring=Ended(*[jnp.zeros(RING, jnp.float32)] * 3),
                      ring_head=jnp.zeros((), jnp.int32), ring_count=jnp.zeros((), jnp.int32),
                      failed=jnp.zeros((), bool), env_steps=jnp.zeros((), jnp.int32))

    def sgd_step(carry, minibatch):
        params, opt_state, norm, key = carry
        key, k_loss = jax.random.split(key)
        (loss, _), params, opt_state = step_fn(params, norm, minibatch, k_loss, optimizer_state=opt_state)
        return (params, opt_state, norm, key), loss

    def epoch(carry, key):
        params, opt_state, norm, data = carry
        k_perm, k_sgd = jax.random.split(key)
        # Minibatches of whole unrolls (GAE runs along time inside the loss): shuffle the env axis.
        shuffled = jax.tree_util.tree_map(lambda x: jax.random.permutation(k_perm, x, axis=0), data)
        mbs = jax.tree_util.tree_map(
            lambda x: x.reshape((cfg.num_minibatches, -1) + x.shape[1:]), shuffled)
        (params, opt_state, _, _), losses = jax.lax.scan(sgd_step, (params, opt_state, norm, k_sgd), mbs)
        return (params, opt_state, norm, data), losses

    # An update is a rollout, then learning from it; the two are separate
    # functions so that scripts/profile_update.py can time each alone.
    def rollout(key, m: Member, model, body):
        """(env state, transitions with leaves [T, N, ...]) of one unroll."""
        policy = make_policy((m.normalizer, m.params.policy))
        envs = envs_for(model, body)
        return acting.generate_unroll(envs, envs.refresh(m.env_state), policy, key, cfg.unroll_length,
                                      extra_fields=EXTRA_FIELDS)

    def learn(key, m: Member, data):
        """(params, opt_state, normalizer, losses [epochs, minibatches]) after
        the observation statistics and ``num_epochs`` of SGD on ``data``."""
        norm = running_statistics.update(m.normalizer, data.observation, std_min_value=STD_MIN)
        batch = jax.tree_util.tree_map(lambda x: jnp.swapaxes(x, 0, 1), data)     # [N, T, ...]
        (params, opt_state, _, _), losses = jax.lax.scan(
            epoch, (m.params, m.opt_state, norm, batch), jax.random.split(key, cfg.num_epochs))
        return params, opt_state, norm, losses

    def update(m: Member, model, body):
        key, k_roll, k_sgd = jax.random.split(m.key, 3)
        env_state, data = rollout(k_roll, m, model, body)
        ok = _finite((data.observation, data.reward, data.next_observation))
        params, opt_state, norm, losses = learn(k_sgd, m, data)
        ok = ok & _finite((params, norm.mean, norm.std)) & ~m.failed
        # Finished episodes of this update, in time order.
        ended = (1.0 - data.discount) > 0                                          # [T, N]
        ex = data.extras["state_extras"]
        ring, head, count = _push_ring(m.ring, m.ring_head, m.ring_count,
                                       Ended(ex["ended_return"], ex["ended_success"], ex["ended_fuel"]), ended)
        new = Member(key=key, params=params, opt_state=opt_state, normalizer=norm, env_state=env_state,
                     ring=ring, ring_head=head, ring_count=count, failed=~ok,
                     env_steps=m.env_steps + cfg.steps_per_update)
        # A failed member keeps its last good state (only `failed` changes), so
        # no NaN ever reaches its parameters, and its outputs are masked below.
        out = jax.tree_util.tree_map(lambda a, b: jnp.where(ok, a, b), new, m.replace(failed=jnp.ones((), bool)))
        n = jnp.sum(ended)
        mean_of = lambda x: jnp.where(ok & (n > 0), jnp.sum(jnp.where(ended, x, 0.0)) / jnp.maximum(n, 1), jnp.nan)
        curve = Curve(mean_return=mean_of(ex["ended_return"]), success_rate=mean_of(ex["ended_success"]),
                      fuel_used=mean_of(ex["ended_fuel"]), episodes=jnp.where(ok, n, 0),
                      F=fitness(out), loss=jnp.where(ok, jnp.mean(losses), jnp.nan))
        return out, curve

    return MemberFns(init=init, update=update, rollout=rollout, learn=learn, nets=nets)


@dataclasses.dataclass(frozen=True)
class MemberFns:
    """One member's functions (unbatched; :func:`population` batches them)."""

    init: Callable      # (key, model, body) -> Member
    update: Callable    # (Member, model, body) -> (Member, Curve): rollout, then learn
    rollout: Callable   # (key, Member, model, body) -> (env state, transitions [T, N, ...])
    learn: Callable     # (key, Member, transitions) -> (params, opt_state, normalizer, losses)
    nets: Any


# -- the population ------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Population:
    """Compiled init and chunk functions for P members of one env and config.

    init(keys [P, 2], models, bodies) -> Member[P]
    start(keys, models, bodies) -> (Member[P], chunk): init, compiling the chunk meanwhile
    chunk(members, models, bodies[, updates]) -> (Member[P], Curve[P, K]):
    the first ``updates`` (at most K, all K by default) of the chunk's K
    updates; the curve's other columns are NaN.
    """

    init: Callable
    run_chunk: Callable
    networks: Any
    updates: int
    compile_ahead: bool = False

    def start(self, keys, models, bodies) -> tuple[Member, Callable]:
        """``(init(keys, models, bodies), chunk)``, where ``chunk`` is
        :meth:`chunk` for these members. With ``compile_ahead``, its program
        is compiled meanwhile on another thread (:mod:`ahead`), so the first
        chunk waits only for what is left of that compilation: init's own
        (its MJX pass for the wrench matrices) no longer adds to it."""
        program = self.run_chunk
        if self.compile_ahead and jax.process_count() == 1 and not ahead.turned_off():
            # The members will live where init puts them: with the bodies.
            where = getattr(jax.tree_util.tree_leaves(bodies)[0], "sharding", None)
            members = ahead.placed(jax.eval_shape(self.init, keys, models, bodies), where)
            program = ahead.start(self.run_chunk, members, models, bodies, jnp.int32(0))
        return self.init(keys, models, bodies), functools.partial(self.chunk, program=program)

    def chunk(self, members, models, bodies, updates: int | None = None, program: Callable | None = None):
        n = self.updates if updates is None else updates
        if not 0 < n <= self.updates:
            raise ValueError(f"a chunk runs 1 to {self.updates} updates, not {n}")
        return (program or self.run_chunk)(members, models, bodies, jnp.int32(n))


def population(env: pursuit.PursuitEnv, in_axes, cfg: PPOConfig, updates: int | None = None,
               over: str | None = None, mesh=None) -> Population:
    """Build the jitted population functions. ``env`` is any member's env (its
    model and body are swapped inside); ``in_axes`` the batched model's, from
    :func:`mjcf.batch_models`; bodies are batched on axis 0.

    ``over`` is how the population axis is run: "vmap" (one vectorised program,
    the fast choice on accelerators) or "map" (``lax.map``, one member after
    another through the same compiled body). On CPU the env axis already fills
    the vector units, so "map" costs nothing there, and it makes a member's
    numbers bit-identical whatever P is: XLA compiles a batched op differently
    for different batch sizes, so under vmap the last bits depend on P. The
    default is "map" on CPU and "vmap" elsewhere.

    ``mesh``: a 1-D ``jax.sharding.Mesh`` with axis "pop". The population axis
    is then split over its devices with ``shard_map``, each device running its
    own P / devices members; shared model leaves are replicated. P must be a
    multiple of the device count.
    """
    fns = member_fns(env, cfg)
    init_one, update_one, nets = fns.init, fns.update, fns.nets
    k = updates or cfg.updates_per_chunk
    over = over or ("map" if jax.default_backend() == "cpu" else "vmap")
    if over not in ("map", "vmap"):
        raise ValueError(f"over must be 'map' or 'vmap', got {over!r}")

    # Jitted so that the trace of an update is made once and reused: the cond
    # below and the shape of its skipped branch would each trace it again, and
    # one trace takes seconds of host time (the chunk's whole trace went from
    # 6.1 to 3.4 s on a 2-core CPU).
    update_traced = jax.jit(update_one)

    def chunk_one(m, model, body, active):
        # A run whose updates are not a multiple of k ends on a shorter chunk.
        # It runs through this same program with the updates past ``active``
        # skipped: a program of its own would compile the whole trainer again
        # (about 50 s on a GPU) to save a few updates. ``active`` is the same
        # for every member, so under vmap the cond stays a branch.
        def skip(m):
            curve = jax.eval_shape(update_traced, m, model, body)[1]
            return m, jax.tree_util.tree_map(lambda c: jnp.full(c.shape, jnp.nan, c.dtype)
                                             if jnp.issubdtype(c.dtype, jnp.floating)
                                             else jnp.zeros(c.shape, c.dtype), curve)

        def body_fn(m, i):
            return jax.lax.cond(i < active, lambda m: update_traced(m, model, body), skip, m)
        return jax.lax.scan(body_fn, m, jnp.arange(k))

    def batched(fn, n_shared=0):
        """fn(x, model, body, *shared) over the population; ``shared``
        (n_shared trailing arguments) are the same for every member."""
        if over == "vmap":
            return jax.vmap(fn, in_axes=(0, in_axes, 0) + (None,) * n_shared)

        def mapped(x, models, bodies, *shared):
            # Batched model leaves travel through the loop; shared ones are closed over.
            leaves, treedef = jax.tree_util.tree_flatten(models)
            axes = treedef.flatten_up_to(in_axes)
            moving = [l for l, a in zip(leaves, axes) if a is not None]
            p = jax.tree_util.tree_leaves(bodies)[0].shape[0]
            # XLA compiles a loop over a population of one differently from
            # the loop every larger population runs (its trip count and its
            # size-1 slices are simplified away), and the lone member would
            # then round differently. So one member is stored twice and the
            # loop, whose trip count XLA cannot see, runs once.
            xs = (x, moving, bodies)
            if p == 1:
                xs = jax.tree_util.tree_map(lambda a: jnp.concatenate([a, a]), xs)
            fixed = [l for l, a in zip(leaves, axes) if a is None]

            # Everything as arguments, nothing closed over, so that the trace
            # made for the output shapes is the one the loop reuses.
            @jax.jit
            def one(i, xs, fixed, shared):
                xi, mov, body = jax.tree_util.tree_map(lambda a: a[i], xs)
                it_mov, it_fixed = iter(mov), iter(fixed)
                model = treedef.unflatten([next(it_mov) if a is not None else next(it_fixed) for a in axes])
                return fn(xi, model, body, *shared)

            out = jax.tree_util.tree_map(lambda s: jnp.zeros((max(p, 2),) + s.shape, s.dtype),
                                         jax.eval_shape(one, jnp.int32(0), xs, fixed, shared))

            def loop(i, out):
                return jax.tree_util.tree_map(lambda o, y: o.at[i].set(y), out, one(i, xs, fixed, shared))
            out = jax.lax.fori_loop(0, jax.lax.optimization_barrier(jnp.int32(p)), loop, out)
            return jax.tree_util.tree_map(lambda o: o[:p], out)
        return mapped

    # No buffer donation: init may forward model buffers into the state, and
    # donating those hung the jax 0.10.2 CPU runtime for us.
    def sharded(fn, n_shared=0):
        if mesh is None:
            return fn
        from jax.sharding import PartitionSpec as PS

        model_specs = jax.tree_util.tree_map(lambda ax: PS() if ax is None else PS("pop"), in_axes,
                                             is_leaf=lambda x: x is None)
        # Members never talk to each other, so there is nothing for check_vma to check.
        return jax.shard_map(fn, mesh=mesh, in_specs=(PS("pop"), model_specs, PS("pop")) + (PS(),) * n_shared,
                             out_specs=PS("pop"), check_vma=False)

    # A sharded population's arguments carry shardings that an ahead
    # compilation from shapes alone would not match.
    return Population(init=jax.jit(sharded(batched(init_one))),
                      run_chunk=jax.jit(sharded(batched(chunk_one, 1), 1)), networks=nets, updates=k,
                      compile_ahead=mesh is None)


_POPULATIONS: dict = {}
_POPULATIONS_KEPT = 8
_POPULATIONS_BUILT = [0]


def cached_population(env: pursuit.PursuitEnv, in_axes, cfg: PPOConfig, updates: int, mesh=None) -> Population:
    """:func:`population`, built once per configuration and then reused.

    An evolution calls :func:`train` once per generation, with new bodies of
    the same shapes. The compiled functions take the models and bodies as
    arguments (``env``'s own are swapped out inside), so the program of one
    generation serves the next; building it afresh would trace and compile
    the whole trainer again every generation (35-40 s on a 2-core CPU for the
    quick preset). The key holds everything the program depends on besides
    argument shapes, which ``jax.jit`` tells apart itself: the env's kind and
    configs, the PPO config, the chunk length, the mesh, which model leaves
    are batched, and the backend (see ``loops``).
    """
    axes, treedef = jax.tree_util.tree_flatten(in_axes, is_leaf=lambda x: x is None)
    # The run's length reaches the program only through a learning-rate decay.
    program_cfg = cfg if cfg.learning_rate_end is not None else dataclasses.replace(cfg, total_steps=1)
    key = (type(env), env.fleeing, env.task, env.phys, program_cfg, updates, mesh, treedef, tuple(axes),
           jax.default_backend())
    if key not in _POPULATIONS:
        while len(_POPULATIONS) >= _POPULATIONS_KEPT:
            _POPULATIONS.pop(next(iter(_POPULATIONS)))
        _POPULATIONS[key] = population(env, in_axes, cfg, updates, mesh=mesh)
        _POPULATIONS_BUILT[0] += 1
    return _POPULATIONS[key]


def compiled_programs() -> int:
    """How many population programs :func:`cached_population` has built so far."""
    return _POPULATIONS_BUILT[0]


def member_keys(seed: int, p: int):
    """Independent keys [P, 2] of the members: member i's key depends on (seed, i) only,
    so a member trained alone with keys[i:i+1] sees the same randomness."""
    base = jax.random.PRNGKey(seed)
    return jnp.stack([jax.random.fold_in(base, i) for i in range(p)])


@functools.lru_cache(maxsize=None)
def varying_leaves(slots: int, morph, phys) -> tuple[str, ...]:
    """The mjx.Model leaves that differ between bodies of ``slots`` modules,
    found on a fixed probe of random bodies of every size.

    :func:`population_setup` batches these even when one population happens
    to agree on some of them: the set of batched leaves is part of the
    compiled program (``cached_population``), so it must not change from one
    generation's children to the next.
    """
    from spacemod_mjx import operators
    from spacemod_mjx.config import GenomeConfig

    gcfg = GenomeConfig(max_modules=slots)
    sizes, per_size = sorted({2, 3, slots // 2, slots}), 8
    # Every size from one program: a program per size cost every process
    # that trains ~12 s of CPU compiling.
    keys = jnp.concatenate([jax.random.split(jax.random.PRNGKey(n), per_size) for n in range(len(sizes))])
    pop, ok = operators.random_genomes(keys, jnp.repeat(jnp.asarray(sizes), per_size), gcfg)
    host = jax.tree_util.tree_map(np.asarray, pop)
    probe = [jax.tree_util.tree_map(lambda x: x[i], host) for i in np.flatnonzero(np.asarray(ok))]
    _, axes = mjcf.batch_models(probe, morph, phys)
    flat = jax.tree_util.tree_flatten_with_path(axes, is_leaf=lambda x: x is None)[0]
    return tuple(jax.tree_util.keystr(path, simple=True, separator=".") for path, ax in flat if ax == 0)


def population_setup(genomes: Sequence, env_name, task, phys, morph):
    """Host helper: (template env, batched models, in_axes, bodies [P]) for a
    list of genomes. ``env_name``: one environment for all, or one per genome
    (``pursuit.for_population``: bodies of both environments are then
    TaggedBody)."""
    genomes = list(genomes)
    names = [env_name] * len(genomes) if isinstance(env_name, str) else list(env_name)
    if len(names) != len(genomes):
        raise ValueError(f"{len(names)} environment names for {len(genomes)} genomes")
    models, in_axes = mjcf.batch_models(genomes, morph, phys,
                                        force=varying_leaves(genomes[0].max_modules, morph, phys))
    bodies = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *[
        physics.body_from_genome(jax.tree_util.tree_map(jnp.asarray, g), morph, phys) for g in genomes])
    env, bodies = pursuit.for_population(names, mjcf.model_slice(models, in_axes, 0), bodies, task, phys)
    return env, models, in_axes, bodies


def population_slice(models, in_axes, bodies, idx: Sequence[int]):
    """The members ``idx`` of a batched population, still batched (same in_axes)."""
    idx = jnp.asarray(list(idx))
    take = lambda ax, x: x if ax is None else jnp.take(x, idx, axis=ax)
    return (jax.tree_util.tree_map(take, in_axes, models, is_leaf=lambda x: x is None),
            jax.tree_util.tree_map(lambda x: x[idx], bodies))


def shard_population(tree, in_axes=None, mesh=None):
    """Put the population axis (axis 0, or ``in_axes`` per leaf) on a 1-D device mesh;
    other leaves are replicated. P must be a multiple of the device count."""
    from jax.sharding import Mesh, NamedSharding, PartitionSpec as PS

    mesh = mesh or Mesh(np.array(jax.devices()), ("pop",))
    many = jax.process_count() > 1

    def put(x, ax=0):
        if many and isinstance(x, jax.Array):
            # Every process holds the same value: place it from the host, as
            # moving a process-local array onto other processes' devices is a
            # transfer the CPU collectives do not make.
            x = np.asarray(x)
        if ax is None or not hasattr(x, "shape"):
            return jax.device_put(x, NamedSharding(mesh, PS()))
        spec = [None] * x.ndim
        spec[ax] = "pop"
        return jax.device_put(x, NamedSharding(mesh, PS(*spec)))
    if in_axes is None:
        return jax.tree_util.tree_map(put, tree)
    return jax.tree_util.tree_map(lambda ax, x: put(x, ax), in_axes, tree, is_leaf=lambda x: x is None)


@dataclasses.dataclass
class Result:
    """Host results of :func:`train`: members (Member[P], on the devices; on the
    host when several processes share the population),
    curves (dict of [P, updates] numpy arrays), F [P], failed [P], wall seconds
    (initialisation and training), setup seconds (compiling the bodies' models
    on the host, before them), and the success rate and fuel (kg) [P] of the
    same last RING finished episodes as F (NaN where F is)."""

    members: Member
    curves: dict
    F: np.ndarray
    failed: np.ndarray
    wall: float
    setup: float = 0.0
    success_rate: np.ndarray | None = None
    fuel_used: np.ndarray | None = None


def train(key_seed, genomes: Sequence, env_name, cfg: PPOConfig, task, phys, morph,
          log: Callable[[str], None] | None = print, shard: bool = False, bodies_override=None,
          on_chunk: Callable[[int, Member], None] | None = None) -> Result:
    """Train one policy per genome, all at once; print one progress line per chunk.

    ``key_seed``: an int (member i's key is then ``member_keys(key_seed, P)[i]``)
    or the members' keys [P, 2] themselves. ``env_name``: the environment of
    every member, or a list of one per genome (FEEnv and MEEnv bodies then
    train in one program, each member as it would alone, up to round-off).

    ``on_chunk(updates_done, members)`` is called once before the first
    update and after every chunk (with any padding members, see ``shard``).

    ``shard``: split the population over all devices (padded to a multiple of
    their count with copies of the last member, which the result leaves out).

    ``bodies_override`` replaces the bodies (tests use it to force a NaN member).
    """
    p = len(genomes)
    keys = member_keys(key_seed, p) if np.ndim(key_seed) == 0 else jnp.asarray(key_seed)
    if keys.shape[0] != p:
        raise ValueError(f"{keys.shape[0]} member keys for {p} genomes")
    # Sharding needs P to be a multiple of the device count: pad with copies
    # of the last member, trained alongside and dropped from the result.
    pad = (-p) % jax.device_count() if shard and jax.device_count() > 1 and bodies_override is None else 0
    if pad:
        genomes = list(genomes) + [genomes[-1]] * pad
        if not isinstance(env_name, str):
            env_name = list(env_name) + [env_name[-1]] * pad
        keys = jnp.concatenate([keys, jnp.repeat(keys[-1:], pad, axis=0)])
    setup_start = time.perf_counter()
    env, models, in_axes, bodies = population_setup(genomes, env_name, task, phys, morph)
    setup = time.perf_counter() - setup_start
    if bodies_override is not None:
        bodies = bodies_override
    mesh = None
    if shard and jax.device_count() > 1 and (p + pad) % jax.device_count() == 0:
        from jax.sharding import Mesh
        mesh = Mesh(np.array(jax.devices()), ("pop",))
        keys, bodies = shard_population(keys, mesh=mesh), shard_population(bodies, mesh=mesh)
        models = shard_population(models, in_axes, mesh=mesh)
    total = cfg.num_updates
    chunk = min(cfg.updates_per_chunk, total)
    pop = cached_population(env, in_axes, cfg, chunk, mesh=mesh)
    start = time.perf_counter()
    members, run_chunk = pop.start(keys, models, bodies)
    curves, done = [], 0
    if on_chunk:
        on_chunk(0, members)
    while done < total:
        n = min(chunk, total - done)
        t0 = time.perf_counter()
        members, c = run_chunk(members, models, bodies, n)
        c = jax.tree_util.tree_map(lambda x: x[:p, :n], cluster.to_host(c))
        curves.append(c)
        done += c.loss.shape[1]
        if on_chunk:
            on_chunk(done, members)
        if log:
            dt = time.perf_counter() - t0
            sps = p * c.loss.shape[1] * cfg.steps_per_update / dt
            means = lambda x: np.nanmean(x) if np.isfinite(x).any() else np.nan
            ret = means(c.mean_return[:, -1])
            suc = means(cluster.to_host(ended_means(members).success)[:p])
            failed = int(cluster.to_host(members.failed)[:p].sum())
            log(f"update {done}/{total}  steps/member {done * cfg.steps_per_update}  {sps:,.0f} steps/s  "
                f"return {ret:.1f}  success {suc:.2f}  F {means(c.F[:, -1]):.1f}  failed {failed}/{p}")
    joined = {f.name: np.concatenate([getattr(c, f.name) for c in curves], axis=1)
              for f in dataclasses.fields(Curve)}
    last = jax.tree_util.tree_map(lambda x: np.asarray(x)[:p], cluster.to_host(ended_means(members)))
    if jax.process_count() > 1:      # the members are spread over processes: gather them here
        members = cluster.to_host(members)
    if pad:
        members = jax.tree_util.tree_map(lambda x: x[:p], members)
    return Result(members=members, curves=joined, F=last.ret, failed=cluster.to_host(members.failed),
                  wall=time.perf_counter() - start, setup=setup, success_rate=last.success, fuel_used=last.fuel)


def deterministic_policy(nets, normalizer, policy_params) -> Callable:
    """act(obs [..., OBS_SIZE]) -> action [..., 3]: the mode of the squashed Gaussian."""
    policy = ppo_networks.make_inference_fn(nets)((normalizer, policy_params), deterministic=True)
    return lambda obs: policy(obs, None)[0]


def save_result(out, result: Result, genomes: Sequence, env_name: str, configs: dict) -> list:
    """Write DIR/member_<i>/ checkpoints (policy_io format) for every member; returns their paths."""
    from pathlib import Path

    from spacemod_mjx import policy_io

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"member_{i}" for i in range(len(genomes))]
    policy_io.save_trained(paths, range(len(genomes)), result, jax.device_get(result.members), genomes,
                           [env_name] * len(genomes), configs)
    return paths
