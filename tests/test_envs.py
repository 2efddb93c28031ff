"""FEEnv / MEEnv: reset, step, rewards, termination, batching, the reference law."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from spacemod_mjx import genome_json as J, mjcf, orbit, physics, reference
from spacemod_mjx.benchmarks import random_bodies
from spacemod_mjx.config import PhysicsConfig, TaskConfig
from spacemod_mjx.envs import pursuit

from conftest import GENOMES

TASK = TaskConfig()


@functools.lru_cache(maxsize=None)
def env(name="feenv", phys=PhysicsConfig(), task=TASK):
    return pursuit.for_genome(name, J.load(GENOMES / "six_thrusters.json"), task, phys=phys)


@functools.lru_cache(maxsize=None)
def jitted(name="feenv", phys=PhysicsConfig(), task=TASK):
    e = env(name, phys, task)
    return jax.jit(e.reset), jax.jit(e.step)


@functools.lru_cache(maxsize=None)
def with_sim(name="feenv", phys=PhysicsConfig(), task=TASK):
    return jax.jit(env(name, phys, task).with_sim)


def place(state, rho_p, v_p, rho_e=(0.0, 0.0, 0.0), v_e=(0.0, 0.0, 0.0), of=("feenv",)):
    """A hand-set state: positions and velocities relative to the reference
    point, for the env of ``env(*of)``."""
    sim = state.pipeline_state
    sim = sim.replace(pursuer=orbit.rel_state(jnp.asarray(rho_p), jnp.asarray(v_p)),
                      evader=orbit.rel_state(jnp.asarray(rho_e), jnp.asarray(v_e)))
    return with_sim(*of)(state, sim)


def test_reset_and_step_jit_with_documented_shapes():
    reset, step = jitted()
    s = reset(jax.random.PRNGKey(0))
    assert s.obs.shape == (pursuit.OBS_SIZE,) and env().observation_size == 37 and env().action_size == 3
    assert float(s.metrics["distance"]) == pytest.approx(TASK.start_distance, abs=0.05)
    assert float(s.obs[15]) == 1.0 and float(s.obs[16]) == 1.0          # full tank, full time
    assert np.allclose(np.asarray(s.obs[17:24]), [1, 0, 0, 0, 0, 0, 0], atol=1e-6)  # on the LVLH target
    assert np.allclose(np.linalg.norm(np.asarray(s.obs[0:3])), 1.0, atol=1e-5)
    s2 = step(s, jnp.array([0.3, -0.2, 0.1]))
    assert np.isfinite(np.asarray(s2.obs)).all() and float(s2.metrics["time"]) == 100.0
    assert 0 < float(s2.obs[15]) < 1.0 and float(s2.obs[16]) == pytest.approx(1 - 1 / TASK.episode_steps)
    assert np.abs(np.asarray(s2.obs)).max() < 10
    # Log-scaled miss and position (1 km scale), and the plan, which the
    # hand-made law flies (its demand is the plan over the burn).
    r = np.linalg.norm(np.asarray(s.obs[0:3])) * TASK.start_distance
    assert np.linalg.norm(np.asarray(s.obs[31:34])) == pytest.approx(np.log1p(r / TASK.d_work), rel=1e-4)
    dv = np.asarray(reference.velocity_to_gain(s.pipeline_state, PhysicsConfig()))
    assert np.allclose(np.asarray(s.obs[34:37]), dv / pursuit.VELOCITY_SCALE, atol=1e-5) and np.linalg.norm(dv) > 1
    off = pursuit.make("feenv", env().model, env().body, dataclasses.replace(TASK, plan="off"))
    obs_off = np.asarray(jax.jit(off.observe)(s.pipeline_state))
    # The two programs fuse differently: the attitude error's zeros come out as 0 or ~1e-8.
    assert np.array_equal(obs_off[34:37], np.zeros(3)) and np.allclose(obs_off[:34], np.asarray(s.obs[:34]), atol=1e-6)
    assert env().plan == "fixed" and pursuit.make("meenv", env().model, env().body, TASK).plan == "cheapest"
    # The cheapest plan never asks for more than the fixed one.
    cheap = np.asarray(reference.velocity_to_gain(s.pipeline_state, PhysicsConfig(), reference.PLANS["cheapest"]))
    assert np.linalg.norm(cheap) <= np.linalg.norm(dv) * (1 + 1e-5)


def test_coast_plan_is_an_intercept_under_the_full_gravity():
    # From fresh 50 km starts, the "coast" plan applied at once puts the
    # pursuer's coast through the 1 km shell (a median 0.4 km off); the CW
    # plan to a fixed arrival misses by more (1.3 km). Applied, it leaves
    # almost nothing to gain.
    coast = env("feenv", PhysicsConfig(), dataclasses.replace(TASK, plan="coast"))
    horizon, samples = TASK.shaping_horizon, TASK.shaping_samples

    def trial(key):
        s = coast.reset(key)
        sim = s.pipeline_state
        frame = orbit.lvlh(sim.ref, 0.0)
        closest = lambda dv: orbit.coast_closest_point(
            sim.ref, 0.0, sim.pursuer.replace(v=sim.pursuer.v + frame.T @ dv), sim.evader, horizon, samples)[0]
        dv = coast.planned_velocity(sim)
        after = sim.replace(pursuer=sim.pursuer.replace(v=sim.pursuer.v + frame.T @ dv))
        return (s.obs[34:37], dv, closest(dv), closest(reference.velocity_to_gain(sim, coast.phys)),
                coast.planned_velocity(after))

    obs, dv, miss, miss_cw, again = map(np.asarray, jax.jit(jax.vmap(trial))(jax.random.split(jax.random.PRNGKey(3), 8)))
    assert np.allclose(obs, dv / pursuit.VELOCITY_SCALE, atol=1e-6)
    assert np.all(miss < TASK.d_work) and np.median(miss) < 0.5 * np.median(miss_cw), (miss, miss_cw)
    assert np.all(np.linalg.norm(again, axis=-1) < 0.1 * np.linalg.norm(dv, axis=-1))


def test_residual_policy_adds_its_action_to_the_coast_law():
    # base_law "coast": a zero action flies the law itself (read from the
    # observation, no second orbit prediction); an action adds to its demand.
    task = dataclasses.replace(TASK, base_law="coast")
    res, law = env("feenv", PhysicsConfig(), task), env("feenv", PhysicsConfig(), dataclasses.replace(TASK, plan="coast"))
    assert res.plan == "coast"
    reset, step = jitted("feenv", PhysicsConfig(), task)

    def pair(key, a):
        s = reset(key)
        by_law = law.step(law.reset(key), law.action_for(reference.action(law, s.pipeline_state)))
        return step(s, a).pipeline_state.pursuer.v, by_law.pipeline_state.pursuer.v, s.pipeline_state.pursuer.v

    keys = jax.random.split(jax.random.PRNGKey(4), 4)
    v_res, v_law, v0 = map(np.asarray, jax.jit(jax.vmap(pair, (0, None)))(keys, jnp.zeros(3)))
    assert np.allclose(v_res, v_law, atol=1e-4) and np.all(np.linalg.norm(v_law - v0, axis=-1) > 0.5)
    # (Where the law's demand is already full on an axis, a push that way clips.)
    push = [np.asarray(jax.jit(jax.vmap(pair, (0, None)))(keys, jnp.array([0.0, 0.0, u]))[0]) for u in (1.0, -1.0)]
    assert np.all(np.maximum(*(np.linalg.norm(v - v_res, axis=-1) for v in push)) > 0.05)
    with pytest.raises(ValueError, match="base_law 'coast' reads the coast plan"):
        dataclasses.replace(TASK, base_law="coast", plan="fixed")


def test_success_inside_the_shell_ends_with_bonus():
    reset, step = jitted()
    s = place(reset(jax.random.PRNGKey(1)), (600.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    s2 = step(s, jnp.zeros(3))
    assert float(s2.done) == 1.0 and float(s2.metrics["success"]) == 1.0
    assert float(s2.reward) == pytest.approx(100.0, abs=2.0)
    assert float(s2.info["truncation"]) == 0.0


def test_passing_through_the_shell_between_steps_counts():
    # From 2 km closing at 30 m/s the pursuer is inside the shell only in mid-interval.
    reset, step = jitted()
    s = place(reset(jax.random.PRNGKey(1)), (2000.0, 0.0, 0.0), (-30.0, 0.0, 0.0))
    s2 = step(s, jnp.zeros(3))
    assert float(s2.metrics["distance"]) > TASK.d_work
    assert float(s2.metrics["success"]) == 1.0
    # The interval's closest separation is the substeps' (this pass goes straight through the evader).
    assert float(s2.metrics["closest_distance"]) < TASK.d_safe
    assert float(s.metrics["closest_distance"]) == float(s.metrics["distance"])


def test_too_close_is_not_success():
    reset, step = jitted()
    s = place(reset(jax.random.PRNGKey(1)), (20.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    s2 = step(s, jnp.zeros(3))
    assert float(s2.metrics["success"]) == 0.0 and float(s2.done) == 0.0


def test_boundary_penalty():
    reset, step = jitted()
    s = reset(jax.random.PRNGKey(2))
    up = np.asarray(s.pipeline_state.ref.e1)        # radial at t = 0
    s = place(s, tuple(up * (TASK.boundary_margin + 5_000.0)), (0.0, 0.0, 0.0))
    s2 = step(s, jnp.zeros(3))
    assert float(s2.metrics["out_of_bounds"]) == 1.0 and float(s2.done) == 1.0
    assert float(s2.reward) < -140.0


def test_closing_distance_is_rewarded_and_opening_punished():
    # With the paper's shaping, Delta d is the change of the separation.
    task = dataclasses.replace(TASK, shaping="distance")
    reset, step = jitted(task=task)
    s = reset(jax.random.PRNGKey(3))
    along = np.asarray(s.pipeline_state.ref.e2)
    of = ("feenv", PhysicsConfig(), task)
    closing = step(place(s, tuple(along * 20_000.0), tuple(-along * 10.0), of=of), jnp.zeros(3))
    opening = step(place(s, tuple(along * 20_000.0), tuple(along * 10.0), of=of), jnp.zeros(3))
    d_close = 20_000.0 - float(closing.metrics["distance"])
    placed = place(s, tuple(along * 20_000.0), tuple(-along * 10.0), of=of)
    assert float(env(*of).observed_shaping_distance(placed.obs)) == pytest.approx(20_000.0, rel=1e-6)
    assert d_close > 500.0
    assert float(closing.reward) == pytest.approx(TASK.w_distance * d_close, rel=1e-3)
    assert float(opening.reward) < 0.0
    # Thrust costs omega_2 |u_p|, |u_p| the mean thrust of the burn (at most 50 N here).
    burn = step(place(s, tuple(along * 20_000.0), tuple(-along * 10.0), of=of), jnp.array([1.0, 0.0, 0.0]))
    d_burn = 20_000.0 - float(burn.metrics["distance"])
    thrust = float(burn.metrics["fuel_used"]) * 260.0 * orbit.G0 / PhysicsConfig().burn_time
    assert 10.0 < thrust <= 50.0 + 1e-3
    assert float(burn.reward) == pytest.approx(TASK.w_distance * d_burn - TASK.w_thrust * thrust, abs=1e-3)


def test_potential_based_shaping_discounts_and_ends_at_zero():
    # Delta d = m_before - gamma m_after, with m_after = 0 once the episode
    # ends: a two-step episode's shaping sums to w (m_0 + (1 - gamma) m_1).
    task = dataclasses.replace(TASK, shaping="distance", shaping_zero_at_end=True,
                               shaping_discount=0.99, episode_steps=2)
    of = ("feenv", PhysicsConfig(), task)
    reset, step = jitted(*of)
    s = reset(jax.random.PRNGKey(3))
    along = np.asarray(s.pipeline_state.ref.e2)
    first = step(place(s, tuple(along * 20_000.0), tuple(-along * 10.0), of=of), jnp.zeros(3))
    d1 = float(first.metrics["distance"])
    assert float(first.done) == 0.0 and d1 < 19_500.0
    assert float(first.reward) == pytest.approx(task.w_distance * (20_000.0 - 0.99 * d1), rel=1e-4)
    last = step(first, jnp.zeros(3))
    assert float(last.done) == 1.0 and float(last.info["truncation"]) == 1.0
    assert float(last.reward) == pytest.approx(task.w_distance * d1, rel=1e-4)
    captured = step(place(s, (600.0, 0.0, 0.0), (0.0, 0.0, 0.0), of=of), jnp.zeros(3))
    assert float(captured.metrics["success"]) == 1.0
    assert float(captured.reward) == pytest.approx(100.0 + task.w_distance * 600.0, abs=0.5)
    with pytest.raises(ValueError, match="shaping_discount"):
        dataclasses.replace(TASK, shaping_discount=0.0)


def test_a_body_without_fuel_ends_for_free_only_without_spent_end_needs_fuel():
    """A body with no energy module starts with an empty tank: once the range
    opens, end_when_spent ends its episode at once unless spent_end_needs_fuel
    asks for fuel first, which a body that has some does not notice."""
    empty = J.from_json({"format": "spacemod-genome/1", "modules": [
        {"type": "control"}, {"type": "auxiliary", "parent": 0, "face": "+x"}]})
    sim0 = jitted()[0](jax.random.PRNGKey(5)).pipeline_state
    sim1 = sim0.replace(pursuer=orbit.rel_state(sim0.pursuer.rho * 1.001, sim0.pursuer.v))   # 50 m further
    info = physics.StepInfo(impulse=jnp.float32(0.0), mean_force=jnp.zeros(3), max_rate=jnp.float32(0.0),
                            distance=jnp.full((65,), physics.separation(sim1)))
    ends = {}
    for needs in (False, True):
        task = dataclasses.replace(TASK, shaping="distance", spent_end_needs_fuel=needs)
        for name, g in (("empty", empty), ("six", J.load(GENOMES / "six_thrusters.json"))):
            e = pursuit.for_genome("meenv", g, task)
            spent = sim1.replace(impulse=e.body.impulse_budget)           # a tank used up
            ends[name, needs] = bool(e.outcome(sim0, spent, info)["spent"])
    assert physics.separation(sim1) > physics.separation(sim0)
    assert ends == {("empty", False): True, ("six", False): True, ("empty", True): False, ("six", True): True}


def test_meenv_evader_thrusts_away_at_tmaxe():
    phys = dataclasses.replace(PhysicsConfig(), gravity=False)
    reset, step = jitted("meenv", phys)
    s = place(reset(jax.random.PRNGKey(4)), (3000.0, 4000.0, 0.0), (0.0, 0.0, 0.0), of=("meenv", phys))
    s2 = step(s, jnp.zeros(3))
    dv = np.asarray(s2.pipeline_state.evader.v)
    away = -np.array([3000.0, 4000.0, 0.0]) / 5000.0
    assert np.allclose(dv, away * 100.0 / 150.0 * phys.burn_time, rtol=1e-4, atol=1e-5)
    # FEEnv's evader stays put.
    reset_f, step_f = jitted("feenv", phys)
    s3 = step_f(place(reset_f(jax.random.PRNGKey(4)), (3000.0, 4000.0, 0.0), (0.0, 0.0, 0.0), of=("feenv", phys)),
                jnp.zeros(3))
    assert np.allclose(np.asarray(s3.pipeline_state.evader.v), 0.0)


def test_feenv_and_meenv_start_identically():
    a = jitted("feenv")[0](jax.random.PRNGKey(5))
    b = jitted("meenv")[0](jax.random.PRNGKey(5))
    for x, y in zip(jax.tree_util.tree_leaves(a.pipeline_state), jax.tree_util.tree_leaves(b.pipeline_state)):
        assert np.array_equal(np.asarray(x), np.asarray(y))
    # The observations differ only in the plan: MEEnv's is the cheapest
    # arrival, which at the start asks for no more than FEEnv's fixed one.
    assert np.array_equal(np.asarray(a.obs[:34]), np.asarray(b.obs[:34]))
    assert 0 < np.linalg.norm(np.asarray(b.obs[34:])) <= np.linalg.norm(np.asarray(a.obs[34:])) * (1 + 1e-5)


def test_a_program_of_both_environments_steps_each_body_as_its_own_env():
    fe, me = env("feenv"), env("meenv")
    two = jax.tree_util.tree_map(lambda x: jnp.stack([x, x]), fe.body)
    template, tagged = pursuit.for_population(["feenv", "meenv"], fe.model, two, TASK)
    assert template.fleeing is None and template.plan == "per body"
    assert np.asarray(tagged.fleeing).tolist() == [False, True]

    @jax.jit
    def run(start):
        def one(body, s):
            e = template.with_morphology(fe.model, body)
            return jax.lax.scan(lambda s, _: (e.step(s, jnp.array([0.3, -0.2, 0.1])), None), s, None, length=3)[0]
        return jax.vmap(one)(tagged, jax.tree_util.tree_map(lambda x: jnp.stack([x, x]), start))

    start = place(jitted("feenv")[0](jax.random.PRNGKey(6)), (3000.0, 4000.0, 0.0), (0.0, -1.0, 0.0))
    both = run(start)
    for i, (name, e) in enumerate((("feenv", fe), ("meenv", me))):
        s = start
        for _ in range(3):
            s = jitted(name)[1](s, jnp.array([0.3, -0.2, 0.1]))
        got = jax.tree_util.tree_map(lambda x: np.asarray(x)[i], both)
        for x, y in zip(jax.tree_util.tree_leaves((got.pipeline_state, got.obs, got.reward)),
                        jax.tree_util.tree_leaves((s.pipeline_state, s.obs, s.reward))):
            assert np.allclose(x, np.asarray(y), rtol=1e-6, atol=1e-6), name
    assert float(both.pipeline_state.evader_impulse[0]) == 0.0 < float(both.pipeline_state.evader_impulse[1])


def test_registry_and_bad_name():
    e = env()
    assert isinstance(pursuit.make("meenv", e.model, e.body), pursuit.PursuitEnv)
    with pytest.raises(ValueError, match="unknown env 'xenv'"):
        pursuit.make("xenv", e.model, e.body)


def test_population_of_100_random_genomes_stays_finite():
    # 100 bodies x 1 env x 100 random steps = 10^4 env steps, one jit.
    genomes = random_bodies(jax.random.PRNGKey(9), 100)
    models, in_axes = mjcf.batch_models(genomes)
    bodies = jax.vmap(physics.body_from_genome)(genomes)
    e = pursuit.make("meenv", mjcf.model_slice(models, in_axes, 0), jax.tree_util.tree_map(lambda x: x[0], bodies))
    reset, step = pursuit.population_fns(e, in_axes)

    @jax.jit
    def run(key):
        s = reset(jax.random.split(key, 100).reshape(100, 1, -1), models, bodies)

        def one(s, k):
            a = jax.random.uniform(k, (100, 1, 3), minval=-1, maxval=1)
            s = step(models, bodies, s, a)
            return s, (jnp.all(jnp.isfinite(s.obs)), jnp.all(jnp.isfinite(s.reward)))
        return jax.lax.scan(one, s, jax.random.split(key, 100))

    final, (obs_ok, rew_ok) = run(jax.random.PRNGKey(10))
    assert bool(obs_ok.all()) and bool(rew_ok.all())
    assert final.obs.shape == (100, 1, pursuit.OBS_SIZE)


def test_reference_laws_succeed_on_feenv():
    # The coast law intercepts on the full-gravity coast and then coasts; the
    # CW law keeps correcting a linear plan's kilometres of miss.
    r = reference.evaluate(env(), 4, seed=0)
    cw = reference.evaluate(env(), 4, seed=0, cfg=reference.ReferenceConfig(guidance="cw"))
    assert r["episodes"] == 4 and r["success_rate"] >= 0.75 and cw["success_rate"] >= 0.25, (r, cw)
    assert 0 < r["mean_fuel_used"] < 0.5 * r["tank_kg"] and r["mean_fuel_used"] < 0.5 * cw["mean_fuel_used"]
    assert 0 < cw["mean_fuel_used"] <= cw["tank_kg"] + 1e-6
    with pytest.raises(ValueError, match="guidance must be one of coast, cw"):
        reference.ReferenceConfig(guidance="lambert")
    assert sum(r["ended"].values()) == pytest.approx(1.0) and r["ended"]["captured"] == r["success_rate"]
    assert r["median_closest_failure"] is None or r["median_closest_failure"] > TASK.d_safe


def test_action_deadband_exponent_and_their_inverse():
    e = pursuit.make("feenv", env().model, env().body, TaskConfig(action_deadband=0.2))
    a = jnp.array([0.15, -0.6, 1.0])
    assert np.allclose(np.asarray(e.demand(a)), [0.0, -0.5, 1.0], atol=1e-6)
    assert np.allclose(np.asarray(e.demand(e.action_for(jnp.array([0.0, -0.5, 0.25])))), [0.0, -0.5, 0.25], atol=1e-6)
    paper = pursuit.make("feenv", env().model, env().body, TaskConfig(action_deadband=0.0))
    assert np.allclose(np.asarray(paper.demand(a)), np.asarray(a))        # the paper's u = T_max a
    cubic = pursuit.make("feenv", env().model, env().body, TaskConfig(action_deadband=0.0, action_exponent=3.0))
    assert np.allclose(np.asarray(cubic.demand(jnp.array([0.5, -0.2, 1.0]))), [0.125, -0.008, 1.0], atol=1e-6)
    d = jnp.array([0.3, -0.01, 0.0])
    assert np.allclose(np.asarray(cubic.demand(cubic.action_for(d))), np.asarray(d), atol=1e-6)


def test_predicted_miss_shaping_pays_for_a_collision_course():
    # The reference law's first burn aims the pursuer's coast at the evader:
    # the separation barely changes in that step, the predicted miss
    # collapses, and the shaping pays for it at once.
    reset, step = jitted()
    e = env()
    s = reset(jax.random.PRNGKey(0))
    miss = jax.jit(e.shaping_distance)
    m0 = float(miss(s.pipeline_state))
    # The step reads m0 back from the observation (no second orbit prediction).
    assert float(jax.jit(e.observed_shaping_distance)(s.obs)) == pytest.approx(m0, rel=1e-5)
    s2 = step(s, e.action_for(jax.jit(lambda p: reference.action(e, p))(s.pipeline_state)))
    m1 = float(miss(s2.pipeline_state))
    assert abs(float(s2.metrics["distance"]) - float(s.metrics["distance"])) < 2_000
    assert m0 > 10_000 and m1 < m0 / 5
    assert float(s2.reward) == pytest.approx(TASK.w_distance * (m0 - m1) - TASK.w_thrust * float(
        s2.pipeline_state.impulse) / PhysicsConfig().burn_time, rel=1e-3)


def test_training_curriculum_moves_only_training_starts():
    task = dataclasses.replace(TASK, train_start_distance_min=5_000.0)
    e = pursuit.make("feenv", env().model, env().body, task)
    keys = jax.random.split(jax.random.PRNGKey(6), 64)
    d_train = np.asarray(jax.jit(jax.vmap(lambda k: e.for_training().reset(k).metrics["distance"]))(keys))
    d_eval = np.asarray(jax.jit(jax.vmap(lambda k: e.reset(k).metrics["distance"]))(keys))
    assert d_train.min() >= 4_999.0 and d_train.max() <= 50_001.0 and np.median(d_train) < 25_000.0
    assert np.allclose(d_eval, TASK.start_distance, atol=0.1)
    with pytest.raises(ValueError, match="train_start_distance_min"):
        TaskConfig(train_start_distance_min=60_000.0)
