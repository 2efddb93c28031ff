"""FEEnv and MEEnv: the paper's pursuit-evasion task as Brax environments.

One environment instance holds one morphology: its padded ``mjx.Model`` and
its :class:`~spacemod_mjx.physics.Body`. ``reset`` and ``step`` are pure and
unbatched. A population is run by vmapping over environments and over a
batched model: :func:`population_fns` swaps the morphology inside the vmap,
which is how MuJoCo Playground randomises models.

Observation (``OBS_SIZE`` = 37 floats, the same layout for every morphology
and both dynamics modes). Vectors are in the reference point's local frame
(radial, along-track, orbit normal; ``orbit.lvlh``), velocities as seen in that
turning frame:

====== ======================================================================
0:3    (r_p - r_e) / d_p: relative position
3:6    (v_p - v_e) / 50 m/s: relative velocity
6:9    pursuer velocity relative to the reference point / 50 m/s
9:12   evader velocity relative to the reference point / 50 m/s
12:15  evader position relative to the reference point / d_p (zero until a
       fleeing evader moves)
15     remaining fuel, fraction of the tank
16     remaining time, fraction of the episode
17:21  attitude quaternion, body to local frame, w >= 0 (identity while the
       wheels hold the default target in the "lvlh" guidance frame)
21:24  body rates relative to the local frame, body axes / 1 rad/s
24:27  the zero-effort miss: where the pursuer would pass closest to the
       evader within ``task.shaping_horizon`` if it stopped thrusting now,
       relative position there / d_p (full differential gravity,
       ``orbit.coast_closest_point``; local frame at that time)
27     time until that closest approach / shaping_horizon
28:31  the zero-effort miss again, on a log scale: its direction times
       log(1 + |z| / d_work)
31:34  the relative position on the same log scale
34:37  the velocity to gain for a CW transfer onto the evader
       (``reference.velocity_to_gain``, the CW law's plan) / 50 m/s,
       arriving as :attr:`PursuitEnv.plan` says (``task.plan``): 4,200 s
       after the start in FEEnv, at the cheapest of several arrival times
       in MEEnv; or ``reference.velocity_to_gain_on_track`` ("coast")
====== ======================================================================

The paper observes r_p - r_e and the inertial velocities. Inertial velocities
are ~7.5 km/s, and the 1 m/s differences that matter would be invisible to a
network; in inertial axes a policy would also have to learn the same law once
for every orientation of the orbit plane. In the local frame the linearised
relative motion (Clohessy-Wiltshire) is identical for every episode, so this
is the paper's information in the coordinates where it is simplest. 50 m/s is
of the order of n d_p, the relative speed of a drift-free orbit at 50 km.

Entries 24:37 are functions of entries 0:16 and the known mean motion, so
they add no information; they add the one derived quantity every pursuit
guidance law is built on. The burn that removes a miss z due in t seconds is
close to linear in z (``cw.transition``), while computing z from position and
velocity means finding the minimum of a trigonometric curve, which a small
network would have to learn from scratch in every one of a population's
trainings. Scaled by d_p, a miss of the 1 km that decides success is 0.02,
and after normalisation the network barely tells 500 m from 2 km; the log
scale (0.4 at 500 m, 1.1 at 2 km, 3.9 at 50 km) resolves the last kilometres
as finely as the first tens. Entries 34:37 are a plan, not a command: the
policy decides when and how much of it to fly. Each of the three raised the
capture rate sharply (docs/learning.md).

The action [3] in [-1, 1] is a force demand per axis of the guidance frame
(:meth:`PursuitEnv.demand`). With ``task.base_law = "coast"`` it is added to
the demand of reference.py's coast law (:meth:`PursuitEnv.base_demand`): a
residual policy, which starts from a controller that already intercepts.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from spacemod_mjx import _mjx  # noqa: F401  (before brax: brax.envs imports MJX, which prints on import)
from brax.envs.base import Env, State  # noqa: E402
from flax import struct  # noqa: E402

from spacemod_mjx import attitude, mjcf, orbit, physics, reference, scenario
from spacemod_mjx import genome as G
from spacemod_mjx._mjx import mjx
from spacemod_mjx.config import MorphologyConfig, PhysicsConfig, TaskConfig

OBS_SIZE = 37
REL_POSITION = slice(0, 3)   # in the observation, / start_distance
MISS = slice(24, 27)         # the zero-effort miss, / start_distance
PLAN = slice(34, 37)         # the plan's velocity to gain, / VELOCITY_SCALE
VELOCITY_SCALE = 50.0   # m/s
RATE_SCALE = 1.0        # rad/s


@struct.dataclass
class TaggedBody:
    """A body with the environment it is trained in, for one program that
    trains bodies of both environments together (a sweep over FEEnv and
    MEEnv): the per-member argument :meth:`PursuitEnv.with_morphology` takes
    in place of a bare body. body: physics.Body; fleeing: bool [] (MEEnv).
    Batched like the body, on axis 0."""

    body: physics.Body
    fleeing: jax.Array


class PursuitEnv(Env):
    """The pursuit task for one body. ``fleeing`` makes it MEEnv.

    ``fleeing`` is a Python bool, except in a program that trains bodies of
    both environments: there it is traced, from a :class:`TaggedBody`, and it
    is None in the template env that program is built from."""

    def __init__(self, model: mjx.Model, body: physics.Body, fleeing,
                 task: TaskConfig | None = None, phys: PhysicsConfig | None = None, training: bool = False):
        self.model = model
        self.body = body
        self.fleeing = fleeing
        self.task = task or TaskConfig()
        self.phys = phys or PhysicsConfig()
        self.training = training

    def with_morphology(self, model: mjx.Model, body) -> "PursuitEnv":
        """The same task for another body (leaves may be traced): a
        physics.Body, or a :class:`TaggedBody`, which also sets the environment."""
        if isinstance(body, TaggedBody):
            return PursuitEnv(model, body.body, body.fleeing, self.task, self.phys, self.training)
        return PursuitEnv(model, body, self.fleeing, self.task, self.phys, self.training)

    def for_training(self) -> "PursuitEnv":
        """The env the trainer collects from: its starts follow
        ``task.train_start_distance_min``; evaluation keeps this env's."""
        return PursuitEnv(self.model, self.body, self.fleeing, self.task, self.phys, training=True)

    # -- Env interface ------------------------------------------------------

    @property
    def observation_size(self) -> int:
        return OBS_SIZE

    @property
    def action_size(self) -> int:
        return 3

    @property
    def backend(self) -> str:
        return "mjx"

    def reset(self, rng: jax.Array, wrench=None) -> State:
        """A fresh episode. ``wrench``: this body's actuator wrench [6, A]
        from an earlier state, which saves the reset its MJX pass."""
        distance = self.task.start_distance
        if self.training and self.task.train_start_distance_min > 0:
            rng, k_d = jax.random.split(rng)
            lo, hi = jnp.log(self.task.train_start_distance_min), jnp.log(self.task.start_distance)
            distance = jnp.exp(jax.random.uniform(k_d, minval=lo, maxval=hi))
        sim = scenario.initial_state(rng, self.model, self.phys,
                                     distance, self.task.start_velocity, wrench)
        zero = jnp.zeros((), jnp.float32)
        d = physics.separation(sim)
        metrics = {"distance": d, "closest_distance": d, "fuel_used": zero, "success": zero,
                   "out_of_bounds": zero, "time": zero}
        return State(pipeline_state=sim, obs=self.observe(sim), reward=zero, done=zero,
                     metrics=metrics, info={"truncation": zero})

    def step(self, state: State, action: jax.Array) -> State:
        sim0 = state.pipeline_state
        demand = self.demand(action)
        if self.task.base_law == "coast":
            demand = jnp.clip(demand + self.base_demand(sim0, state.obs), -1.0, 1.0)
        sim, info = physics.control_step(self.body, self.phys, self.fleeing, sim0, demand)
        closest = self.closest_point(sim)       # shared by the reward and the observation
        outcome = self.outcome(sim0, sim, info, closest, state.obs)
        done, truncation = outcome["done"], outcome["truncation"]
        f32 = lambda x: jnp.asarray(x, jnp.float32)
        # Keys a wrapper added (brax's training loop adds "reward") are kept.
        metrics = {**state.metrics, "distance": physics.separation(sim),
                   "closest_distance": jnp.min(info.distance),
                   "fuel_used": physics.fuel_used_kg(sim, self.phys),
                   "success": f32(outcome["success"]), "out_of_bounds": f32(outcome["out_of_bounds"]),
                   "time": sim.steps.astype(jnp.float32) * self.phys.control_interval}
        return state.replace(pipeline_state=sim, obs=self.observe(sim, closest), reward=outcome["reward"],
                             done=f32(done), metrics=metrics, info={**state.info, "truncation": f32(truncation)})

    # -- Task ------------------------------------------------------------------

    def outcome(self, sim0: physics.SimState, sim: physics.SimState, info: physics.StepInfo,
                closest=None, obs0=None) -> dict:
        """Reward and the reasons an episode ends, for one control step
        (``closest``: :meth:`closest_point` of ``sim``, if already computed;
        ``obs0``: the observation of ``sim0``, which holds its shaping distance).

        The shaping distance of ``sim0`` is read back from its observation
        rather than recomputed: the predicted miss is a 60-step orbit
        prediction, computed for that observation one step earlier. Any
        wrapper that restarts an episode restores the observation with the
        simulation state (brax's does), so the two cannot disagree; a state
        set by hand must get its observation from :meth:`with_sim`."""
        task = self.task
        d0, d1 = physics.separation(sim0), physics.separation(sim)
        m0 = self.shaping_distance(sim0) if obs0 is None else self.observed_shaping_distance(obs0)
        m1 = self.shaping_distance(sim, closest)
        # Any substep inside the shell counts: at ~10 m/s a pursuer crosses the
        # 900 m shell in a minute and could slip between two control steps.
        success = jnp.any((info.distance > task.d_safe) & (info.distance < task.d_work))
        t = sim.steps.astype(jnp.float32) * self.phys.control_interval
        radius = jnp.linalg.norm(orbit.position(sim.ref, t) + sim.pursuer.rho)
        out = ((radius < self.phys.orbit_radius - task.boundary_margin)
               | (radius > self.phys.orbit_radius + task.boundary_margin)) & ~success
        empty = self.tank_empty(sim)
        spent = task.end_when_spent & empty & (d1 > d0) & ~success & ~out
        if task.spent_end_needs_fuel:
            spent = spent & (self.body.impulse_budget > 0)
        timeout = sim.steps >= task.episode_steps
        ended = success | out | spent                          # by the task, not by the time limit
        done = ended | timeout
        thrust = info.impulse / self.phys.burn_time          # |u_p|, mean thrust in the burn, N
        if task.shaping_zero_at_end:
            m1 = jnp.where(done, 0.0, m1)
        reward = (task.success_reward * success - task.boundary_penalty * out
                  + task.w_distance * (m0 - task.shaping_discount * m1) - task.w_thrust * thrust)
        return {"reward": reward.astype(jnp.float32), "success": success, "out_of_bounds": out,
                "spent": spent, "timeout": timeout, "done": done, "truncation": timeout & ~ended}

    def tank_empty(self, sim: physics.SimState):
        """Whether the pursuer's fuel is spent [] bool (to round-off: the
        last burn caps the impulse at the budget)."""
        return sim.impulse >= self.body.impulse_budget * (1 - 1e-6)

    def demand(self, action):
        """The physics demand [3] for an action [3] (``task.action_deadband``,
        ``task.action_exponent``)."""
        a = jnp.clip(action, -1.0, 1.0)
        db, p = self.task.action_deadband, self.task.action_exponent
        m = jnp.abs(a) if db == 0 else jnp.maximum(jnp.abs(a) - db, 0.0) / (1.0 - db)
        return jnp.sign(a) * (m if p == 1 else m ** p)

    def base_demand(self, sim: physics.SimState, obs):
        """The coast law's demand [3] in ``sim`` (``task.base_law``), from its
        observation ``obs`` [OBS_SIZE], which holds the law's intercept (the
        coast plan) and the predicted miss: no second orbit prediction."""
        miss = jnp.linalg.norm(obs[MISS]) * self.task.start_distance
        return reference.demand_for(self, sim, reference.coast_gain(miss, obs[PLAN] * VELOCITY_SCALE))

    def action_for(self, demand):
        """The action [3] whose :meth:`demand` is ``demand`` [3] (zero stays zero)."""
        d = jnp.clip(demand, -1.0, 1.0)
        db, p = self.task.action_deadband, self.task.action_exponent
        m = jnp.abs(d) if p == 1 else jnp.abs(d) ** (1.0 / p)
        return jnp.where(d == 0, 0.0, jnp.sign(d) * (db + (1.0 - db) * m))

    def shaping_distance(self, sim: physics.SimState, closest=None):
        """The distance [] m whose decrease the reward pays for (``task.shaping``):
        the current separation, or the closest approach over the next
        ``task.shaping_horizon`` s if the pursuer stopped thrusting now
        (``closest``: :meth:`closest_point` of ``sim``, if already computed)."""
        task = self.task
        if task.shaping == "distance":
            d = physics.separation(sim)
        else:
            d = (self.closest_point(sim) if closest is None else closest)[0]
        return self._shaped(d)

    def observed_shaping_distance(self, obs):
        """:meth:`shaping_distance` from an observation [OBS_SIZE] of the state
        (equal up to float32 round-off: millimetres at 50 km)."""
        part = REL_POSITION if self.task.shaping == "distance" else MISS
        return self._shaped(jnp.linalg.norm(obs[part]) * self.task.start_distance)

    def _shaped(self, d):
        if self.task.shaping_scale > 0:
            return self.task.shaping_scale * jnp.log1p(d / self.task.shaping_scale)
        return d

    def with_sim(self, state: State, sim: physics.SimState) -> State:
        """``state`` moved to the simulation state ``sim`` (a start set by
        hand, for example), with the observation and distance to match."""
        d = physics.separation(sim)
        return state.replace(pipeline_state=sim, obs=self.observe(sim),
                             metrics={**state.metrics, "distance": d, "closest_distance": d})

    @property
    def plan(self) -> str:
        """Which plan entries 34:37 hold: ``task.plan``, by default "fixed" in
        FEEnv and "cheapest" in MEEnv ("per body" where ``fleeing`` is traced)."""
        if self.task.plan:
            return self.task.plan
        if self.task.base_law == "coast":
            return "coast"
        if not isinstance(self.fleeing, bool):
            return "per body"
        return "cheapest" if self.fleeing else "fixed"

    def planned_velocity(self, sim: physics.SimState, track=None) -> jax.Array:
        """Observation entries 34:37 before scaling: the velocity to gain [3]
        m/s of :attr:`plan` (``track``: the coast track of :meth:`closest_point`,
        if already computed)."""
        gain = lambda name: reference.velocity_to_gain(sim, self.phys, reference.PLANS[name])
        if self.plan == "off":
            return jnp.zeros(3)
        if self.plan == "coast":
            track = self.closest_point(sim)[3] if track is None else track
            return reference.velocity_to_gain_on_track(sim, self.phys, track, self.track_interval)
        if self.plan == "per body":
            return jnp.where(self.fleeing, gain("cheapest"), gain("fixed"))
        return gain(self.plan)

    def closest_point(self, sim: physics.SimState):
        """(distance [] m, time from now [] s, pursuer minus evader there [3] m
        in the local frame at that time, the whole coast track [samples, 3] m
        in ECI axes) of the closest approach within ``task.shaping_horizon``
        if neither thrusted from now on (``orbit.coast_track``)."""
        t = sim.steps.astype(jnp.float32) * self.phys.control_interval
        task = self.task
        track, velocity = orbit.coast_track(sim.ref, t, sim.pursuer, sim.evader,
                                            task.shaping_horizon, task.shaping_samples)
        d, dt, p = orbit.closest_on_track(track, velocity, self.track_interval)
        return d, dt, attitude.mv(orbit.lvlh(sim.ref, t + dt), p), track

    @property
    def track_interval(self) -> float:
        """s between the samples of :meth:`closest_point`'s coast track."""
        return self.task.shaping_horizon / (self.task.shaping_samples - 1)

    def observe(self, sim: physics.SimState, closest=None) -> jax.Array:
        """The observation vector [OBS_SIZE] (layout in the module docstring);
        ``closest`` as in :meth:`shaping_distance`."""
        t = sim.steps.astype(jnp.float32) * self.phys.control_interval
        frame = orbit.lvlh(sim.ref, t)
        omega = sim.ref.mean_motion * frame[2]
        p, e = sim.pursuer, sim.evader
        _, v_p = physics.to_local(sim.ref, t, p.rho + p.rho_c, p.v + p.v_c)
        r_e, v_e = physics.to_local(sim.ref, t, e.rho + e.rho_c, e.v + e.v_c)
        r, v = physics.local_relative_state(sim, self.phys)
        _, t_close, miss, track = self.closest_point(sim) if closest is None else closest
        fuel_left = 1.0 - sim.impulse / jnp.maximum(self.body.impulse_budget, 1e-9)
        time_left = 1.0 - sim.steps.astype(jnp.float32) / self.task.episode_steps
        q_local = attitude.quat_mul(attitude.mat_to_quat(frame), sim.q)
        q_local = jnp.where(q_local[0] < 0, -q_local, q_local)
        w_local = sim.w - attitude.mv(attitude.quat_to_mat(sim.q).T, omega)
        d, vs = self.task.start_distance, VELOCITY_SCALE
        # REL_POSITION and MISS are where these land.
        return jnp.concatenate([
            r / d, v / vs, v_p / vs, v_e / vs, r_e / d,
            jnp.where(self.body.impulse_budget > 0, fuel_left, 0.0)[None], time_left[None],
            q_local, w_local / RATE_SCALE, miss / d, (t_close / self.task.shaping_horizon)[None],
            _log_scaled(miss, self.task.d_work), _log_scaled(r, self.task.d_work),
            self.planned_velocity(sim, track) / vs,
        ]).astype(jnp.float32)


def _log_scaled(x, scale):
    """x [3] as its direction times log(1 + |x| / scale): [3], zero at zero."""
    n = jnp.linalg.norm(x)
    return x / jnp.maximum(n, 1e-6) * jnp.log1p(n / scale)


def FEEnv(model, body, task=None, phys=None) -> PursuitEnv:
    """Free-floating evader."""
    return PursuitEnv(model, body, False, task, phys)


def MEEnv(model, body, task=None, phys=None) -> PursuitEnv:
    """Maneuvering evader: flees at T_maxe along the line of sight during its burns."""
    return PursuitEnv(model, body, True, task, phys)


ENVS = {"feenv": FEEnv, "meenv": MEEnv}


def make(name: str, model, body, task: TaskConfig | None = None, phys: PhysicsConfig | None = None):
    """An environment by registry name; configs default to fresh Table 1 values."""
    if name not in ENVS:
        raise ValueError(f"unknown env {name!r} (expected one of {', '.join(ENVS)})")
    return ENVS[name](model, body, task or TaskConfig(), phys or PhysicsConfig())


def for_population(names, model, bodies, task: TaskConfig | None = None,
                   phys: PhysicsConfig | None = None):
    """(template env, per-member bodies) for a population whose member i is
    trained in environment ``names[i]``; ``model`` is any member's and
    ``bodies`` are batched on axis 0. With one environment: that env and the
    bodies as they are. With both: a template whose ``fleeing`` is None and
    the bodies as :class:`TaggedBody`, so that each member's env is set in the
    program (:meth:`PursuitEnv.with_morphology`)."""
    names = list(names)
    for name in set(names):
        if name not in ENVS:
            raise ValueError(f"unknown env {name!r} (expected one of {', '.join(ENVS)})")
    first = jax.tree_util.tree_map(lambda x: x[0], bodies)
    if len(set(names)) == 1:
        return make(names[0], model, first, task, phys), bodies
    fleeing = jnp.asarray([ENVS[n] is MEEnv for n in names])
    return (PursuitEnv(model, first, None, task or TaskConfig(), phys or PhysicsConfig()),
            TaggedBody(body=bodies, fleeing=fleeing))


def for_genome(name: str, g: G.Genome, task: TaskConfig | None = None, phys: PhysicsConfig | None = None,
               morph: MorphologyConfig | None = None) -> PursuitEnv:
    """Host helper: compile one genome's padded model and make its env."""
    phys, morph = phys or PhysicsConfig(), morph or MorphologyConfig()
    model = mjcf.put_model(mjcf.padded_model(g, g.max_modules, morph, phys))
    body = physics.body_from_genome(jax.tree_util.tree_map(jnp.asarray, g), morph, phys)
    return make(name, model, body, task, phys)


def population_fns(env: PursuitEnv, in_axes):
    """Batched reset and step over P morphologies x N envs.

    Returns (reset(keys [P, N], models, bodies), step(models, bodies, states, actions [P, N, 3])).
    ``in_axes`` is the model's, from :func:`mjcf.batch_models`; bodies are batched on axis 0.
    """
    def reset_one(model, body, key):
        return env.with_morphology(model, body).reset(key)

    def step_one(model, body, state, action):
        return env.with_morphology(model, body).step(state, action)

    reset = jax.vmap(jax.vmap(reset_one, in_axes=(None, None, 0)), in_axes=(in_axes, 0, 0))
    step = jax.vmap(jax.vmap(step_one, in_axes=(None, None, 0, 0)), in_axes=(in_axes, 0, 0, 0))
    return (lambda keys, models, bodies: reset(models, bodies, keys)), step
