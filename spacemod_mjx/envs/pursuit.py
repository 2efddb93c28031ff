"""FEEnv and MEEnv: the paper's pursuit-evasion task as Brax environments.

One environment instance holds one morphology: its padded ``mjx.Model`` and
its :class:`~spacemod_mjx.physics.Body`. ``reset`` and ``step`` are pure and
unbatched. A population is run by vmapping over environments and over a
batched model: :func:`population_fns` swaps the morphology inside the vmap,
which is how MuJoCo Playground randomises models.

Observation (``OBS_SIZE`` = 27 floats, every entry of order 1, the same layout
for every morphology and both dynamics modes):

====== ======================================================================
0:3    (r_p - r_e) / d_p: relative position, inertial axes
3:6    pursuer velocity / 10 m/s, relative to the reference point
6:9    evader velocity / 10 m/s, relative to the reference point
9:12   (v_p - v_e) / 10 m/s
12:15  radial unit vector of the reference point at time t
15:18  unit normal of the reference orbit plane
18     remaining fuel, fraction of the tank
19     remaining time, fraction of the episode
20:24  attitude quaternion, body to inertial (identity in paper mode)
24:27  body rates / 1 rad/s (zero in paper mode)
====== ======================================================================

The paper observes the inertial velocities themselves. They are ~7.5 km/s,
and the 1 m/s differences that matter would be invisible to a network, so we
give velocities relative to the reference point (the evader's initial
circular orbit), which differ from the paper's by one common, known vector.
The reference frame (entries 12:18) tells the policy where "down" is, which
the differential gravity depends on.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State

from spacemod_mjx import mjcf, orbit, physics, scenario
from spacemod_mjx import genome as G
from spacemod_mjx._mjx import mjx
from spacemod_mjx.config import MorphologyConfig, PhysicsConfig, TaskConfig

OBS_SIZE = 27
VELOCITY_SCALE = 10.0   # m/s
RATE_SCALE = 1.0        # rad/s


class PursuitEnv(Env):
    """The pursuit task for one body. ``fleeing`` makes it MEEnv."""

    def __init__(self, model: mjx.Model, body: physics.Body, fleeing: bool,
                 task: TaskConfig | None = None, phys: PhysicsConfig | None = None):
        self.model = model
        self.body = body
        self.fleeing = fleeing
        self.task = task or TaskConfig()
        self.phys = phys or PhysicsConfig()

    def with_morphology(self, model: mjx.Model, body: physics.Body) -> "PursuitEnv":
        """The same task for another body (leaves may be traced)."""
        return PursuitEnv(model, body, self.fleeing, self.task, self.phys)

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

    def reset(self, rng: jax.Array) -> State:
        sim = scenario.initial_state(rng, mjx.make_data(self.model), self.phys,
                                     self.task.start_distance, self.task.start_velocity)
        zero = jnp.zeros((), jnp.float32)
        metrics = {"distance": physics.separation(sim), "fuel_used": zero, "success": zero,
                   "out_of_bounds": zero, "time": zero}
        return State(pipeline_state=sim, obs=self.observe(sim), reward=zero, done=zero,
                     metrics=metrics, info={"truncation": zero})

    def step(self, state: State, action: jax.Array) -> State:
        sim0 = state.pipeline_state
        sim, info = physics.control_step(self.model, self.body, self.phys, self.fleeing, sim0, action)
        outcome = self.outcome(sim0, sim, info)
        done = outcome["success"] | outcome["out_of_bounds"] | outcome["spent"] | outcome["timeout"]
        truncation = outcome["timeout"] & ~(outcome["success"] | outcome["out_of_bounds"] | outcome["spent"])
        f32 = lambda x: jnp.asarray(x, jnp.float32)
        metrics = {"distance": physics.separation(sim), "fuel_used": physics.fuel_used_kg(sim, self.phys),
                   "success": f32(outcome["success"]), "out_of_bounds": f32(outcome["out_of_bounds"]),
                   "time": sim.steps.astype(jnp.float32) * self.phys.control_interval}
        return state.replace(pipeline_state=sim, obs=self.observe(sim), reward=outcome["reward"],
                             done=f32(done), metrics=metrics, info={**state.info, "truncation": f32(truncation)})

    # -- Task ------------------------------------------------------------------

    def outcome(self, sim0: physics.SimState, sim: physics.SimState, info: physics.StepInfo) -> dict:
        """Reward and the reasons an episode ends, for one control step."""
        task = self.task
        d0, d1 = physics.separation(sim0), physics.separation(sim)
        # Any substep inside the shell counts: at ~10 m/s a pursuer crosses the
        # 900 m shell in a minute and could slip between two control steps.
        success = jnp.any((info.distance > task.d_safe) & (info.distance < task.d_work))
        t = sim.steps.astype(jnp.float32) * self.phys.control_interval
        radius = jnp.linalg.norm(orbit.position(sim.ref, t) + sim.pursuer.rho)
        out = ((radius < self.phys.orbit_radius - task.boundary_margin)
               | (radius > self.phys.orbit_radius + task.boundary_margin)) & ~success
        empty = sim.impulse >= self.body.impulse_budget * (1 - 1e-6)
        spent = task.end_when_spent & empty & (d1 > d0) & ~success & ~out
        timeout = sim.steps >= task.episode_steps
        thrust = info.impulse / self.phys.burn_time          # |u_p|, mean thrust in the burn, N
        reward = (task.success_reward * success - task.boundary_penalty * out
                  + task.w_distance * (d0 - d1) - task.w_thrust * thrust)
        return {"reward": reward.astype(jnp.float32), "success": success, "out_of_bounds": out,
                "spent": spent, "timeout": timeout}

    def observe(self, sim: physics.SimState) -> jax.Array:
        """The observation vector [OBS_SIZE] (layout in the module docstring)."""
        t = sim.steps.astype(jnp.float32) * self.phys.control_interval
        v_p = sim.pursuer.v + sim.pursuer.v_c
        v_e = sim.evader.v + sim.evader.v_c
        fuel_left = 1.0 - sim.impulse / jnp.maximum(self.body.impulse_budget, 1e-9)
        time_left = 1.0 - sim.steps.astype(jnp.float32) / self.task.episode_steps
        return jnp.concatenate([
            physics.relative_position(sim) / self.task.start_distance,
            v_p / VELOCITY_SCALE, v_e / VELOCITY_SCALE, (v_p - v_e) / VELOCITY_SCALE,
            orbit.direction(sim.ref, t), jnp.cross(sim.ref.e1, sim.ref.e2),
            jnp.where(self.body.impulse_budget > 0, fuel_left, 0.0)[None], time_left[None],
            sim.q, sim.w / RATE_SCALE,
        ]).astype(jnp.float32)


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
