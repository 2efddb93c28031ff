"""Population PPO: isolation, NaN containment, sharding, learning, checkpoints, CLI.

Everything shares one tiny configuration and one compiled P = 4 program (the
CPU compile, ~20 s, is the cost that matters); the sharded run goes in a
subprocess started first, so it compiles while the in-process tests run.
"""

import dataclasses
import functools
import json
import os
import subprocess
import sys

import flax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import State

from spacemod_mjx import cli, genome_json as J, policy_io, ppo
from spacemod_mjx.config import GenomeConfig, MorphologyConfig, PhysicsConfig, PPOConfig, TaskConfig
from spacemod_mjx.envs import pursuit

from conftest import GENOMES

NAMES = ["six_thrusters.json", "paper_fig1.json", "symmetric_cross.json", "six_thrusters.json"]
CFG = PPOConfig(num_envs=8, unroll_length=16, num_minibatches=2, num_epochs=4, updates_per_chunk=4,
                total_steps=8 * 16 * 4)
SEED = 3
CONFIGS = {"ppo": CFG, "task": TaskConfig(), "physics": PhysicsConfig(), "morphology": MorphologyConfig(),
           "genome": GenomeConfig()}
FLAGS = ["--ppo.num-envs", "8", "--ppo.unroll-length", "16", "--ppo.num-minibatches", "2",
         "--ppo.num-epochs", "4", "--ppo.updates-per-chunk", "4", "--steps", str(8 * 16 * 4)]


def leaves_equal(a, b):
    return all(np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True)
               for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)))


def member(tree, i):
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[i], tree)


@pytest.fixture(scope="module")
def sharded_run(tmp_path_factory):
    """`spacemod train` of three of the bodies on 4 forced host devices (padded
    to four members to shard; started now, read last)."""
    out = tmp_path_factory.mktemp("sharded")
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=4"}
    code = ("import sys, jax; assert jax.device_count() == 4; from spacemod_mjx import cli; "
            "sys.exit(cli.main(sys.argv[1:]))")
    proc = subprocess.Popen([sys.executable, "-c", code, "train", *[str(GENOMES / n) for n in NAMES[:3]],
                             "--seed", str(SEED), "--out", str(out / "run"), *FLAGS],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    yield proc, out / "run"
    if proc.poll() is None:
        proc.kill()


@functools.lru_cache(maxsize=None)
def setup():
    gs = [J.load(GENOMES / n) for n in NAMES]
    env, models, in_axes, bodies = ppo.population_setup(gs, "feenv", TaskConfig(), PhysicsConfig(),
                                                        MorphologyConfig())
    return gs, env, models, in_axes, bodies, ppo.cached_population(env, in_axes, CFG, CFG.updates_per_chunk)


def run(models, bodies, keys, chunks=1):
    *_, pop = setup()
    m = pop.init(keys, models, bodies)
    curves = []
    for _ in range(chunks):
        m, c = pop.chunk(m, models, bodies)
        curves.append(jax.tree_util.tree_map(np.asarray, c))
    return m, curves


@functools.lru_cache(maxsize=None)
def clean():
    """The four members, trained for one chunk, then on for the learning test."""
    gs, env, models, in_axes, bodies, pop = setup()
    return run(models, bodies, ppo.member_keys(SEED, 4), chunks=1)


def test_population_runs_and_reports_per_update(sharded_run):
    m, (c,) = clean()
    assert c.mean_return.shape == (4, CFG.updates_per_chunk) and c.F.shape == (4, CFG.updates_per_chunk)
    assert not np.asarray(m.failed).any()
    assert (np.asarray(m.env_steps) == CFG.updates_per_chunk * CFG.steps_per_update).all()
    # What a member reports is of its last 100 finished episodes, as F is.
    i = int(np.argmax(np.asarray(m.ring_count)))
    ring, n = member(m.ring, i), min(int(np.asarray(m.ring_count)[i]), ppo.RING)
    assert n > 0 and set(np.unique(ring.success[:n])) <= {0.0, 1.0}
    means = jax.tree_util.tree_map(lambda x: float(np.asarray(x)[i]), ppo.ended_means(m))
    assert means.ret == pytest.approx(np.mean(ring.ret[:n])) == float(np.asarray(ppo.fitness(m))[i])
    assert means.fuel == pytest.approx(np.mean(ring.fuel[:n])) and means.success == np.mean(ring.success[:n])
    assert np.isfinite(c.loss).all()
    finite = np.isfinite(c.mean_return)
    assert finite.any() and np.isfinite(c.success_rate[finite]).all()


def test_member_alone_is_bit_identical_to_member_in_population():
    gs, env, models, in_axes, bodies, pop = setup()
    m, _ = clean()
    i = 2
    m1, b1 = ppo.population_slice(models, in_axes, bodies, [i])
    alone, _ = run(m1, b1, ppo.member_keys(SEED, 4)[i:i + 1])
    assert leaves_equal(member(m.params, i), member(alone.params, 0))
    assert leaves_equal(member(m.normalizer, i), member(alone.normalizer, 0))
    assert leaves_equal(member(m.ring, i), member(alone.ring, 0))


def test_bodies_of_both_environments_train_in_one_program_as_alone():
    # A sweep group's program: FEEnv and MEEnv members side by side. On the
    # CPU a member's numbers do not depend on its neighbours, so the FEEnv
    # members match the all-FEEnv program bit for bit (the MEEnv ones were
    # checked the same way against an all-MEEnv program, which costs a compile).
    gs, *_ = setup()
    env, models, in_axes, bodies = ppo.population_setup(gs, ["feenv", "meenv", "feenv", "meenv"], TaskConfig(),
                                                        PhysicsConfig(), MorphologyConfig())
    assert isinstance(bodies, pursuit.TaggedBody) and env.fleeing is None
    pop = ppo.cached_population(env, in_axes, CFG, CFG.updates_per_chunk)
    m = pop.init(ppo.member_keys(SEED, 4), models, bodies)
    m, c = pop.chunk(m, models, bodies)
    alone, _ = clean()
    for i in (0, 2):
        assert leaves_equal(member(m.params, i), member(alone.params, i))
        assert leaves_equal(member(m.ring, i), member(alone.ring, i))
    fled = np.asarray(m.env_state.pipeline_state.evader_impulse).max(axis=1)
    assert (fled[[0, 2]] == 0).all() and (fled[[1, 3]] > 0).all()
    assert not np.asarray(m.failed).any() and np.isfinite(np.asarray(c.loss)).all()


def test_a_short_chunk_runs_in_the_same_program():
    # 6 updates at 4 per chunk end on a chunk of 2, which must not compile a
    # program of its own (a GPU spends about 50 s on one).
    gs, env, models, in_axes, bodies, pop = setup()
    m, _ = clean()
    _, c_full = pop.chunk(m, models, bodies)
    short, c_short = pop.chunk(m, models, bodies, 2)
    c_full, c_short = jax.tree_util.tree_map(np.asarray, (c_full, c_short))
    assert leaves_equal(c_short.loss[:, :2], c_full.loss[:, :2])
    assert leaves_equal(c_short.F[:, :2], c_full.F[:, :2]) and np.isnan(c_short.F[:, 2:]).all()
    assert (np.asarray(short.env_steps) == np.asarray(m.env_steps) + 2 * CFG.steps_per_update).all()
    built = ppo.compiled_programs()
    res = ppo.train(SEED, gs, "feenv", dataclasses.replace(CFG, total_steps=6 * CFG.steps_per_update),
                    TaskConfig(), PhysicsConfig(), MorphologyConfig(), log=None)
    assert ppo.compiled_programs() == built
    assert res.curves["loss"].shape == (4, 6) and np.isfinite(res.curves["loss"]).all()
    means = ppo.ended_means(res.members)
    for got, want in ((res.F, means.ret), (res.success_rate, means.success), (res.fuel_used, means.fuel)):
        assert np.array_equal(got, np.asarray(want), equal_nan=True)
    with pytest.raises(ValueError, match="1 to 4 updates"):
        pop.chunk(m, models, bodies, 5)


def test_nan_member_fails_alone_and_others_are_unchanged():
    gs, env, models, in_axes, bodies, pop = setup()
    m, (c,) = clean()
    bad_bodies = bodies.replace(mass=bodies.mass.at[3].set(jnp.nan))
    bad, (cb,) = run(models, bad_bodies, ppo.member_keys(SEED, 4))
    assert np.asarray(bad.failed).tolist() == [False, False, False, True]
    assert np.isnan(np.asarray(ppo.fitness(bad))[3]) and np.isnan(cb.F[3]).all() and np.isnan(cb.loss[3]).all()
    # The failed member keeps its initial (finite) parameters; nothing NaN is stored.
    assert all(np.isfinite(np.asarray(x)).all() for x in jax.tree_util.tree_leaves(bad.params))
    for i in range(3):
        assert leaves_equal(member(m.params, i), member(bad.params, i))
        assert leaves_equal(member(c, i), member(cb, i))


def test_one_compiled_program_serves_other_bodies():
    # Evolution reuses one generation's program for the next one's bodies.
    # The program closes over the env of the bodies it was built for; fed
    # other bodies, it must give exactly what a program built for them does.
    gs, env, models, in_axes, bodies, pop = setup()
    rotated = gs[1:] + gs[:1]
    env_r, models_r, in_axes_r, bodies_r = ppo.population_setup(rotated, "feenv", TaskConfig(), PhysicsConfig(),
                                                                MorphologyConfig())
    flat = lambda t: jax.tree_util.tree_flatten(t, is_leaf=lambda x: x is None)
    assert flat(in_axes_r) == flat(in_axes)
    keys = ppo.member_keys(SEED + 1, 4)
    fresh = ppo.population(env_r, in_axes_r, CFG)
    # start() compiles the chunk program on another thread while init runs;
    # every chunk then runs that program, and jit never compiles its own.
    want, chunk = fresh.start(keys, models_r, bodies_r)
    got = pop.init(keys, models_r, bodies_r)
    assert leaves_equal(want, got)
    for _ in range(2):
        want, _ = chunk(want, models_r, bodies_r)
        got, _ = pop.chunk(got, models_r, bodies_r)
    assert leaves_equal(want.params, got.params) and leaves_equal(want.ring, got.ring)
    assert fresh.run_chunk._cache_size() == 0
    # ppo.train finds the program by its configuration, not by the bodies.
    assert ppo.cached_population(env_r, in_axes_r, CFG, CFG.updates_per_chunk) is pop
    # Bodies that happen to agree on leaves that bodies in general do not
    # (here four copies of one) are batched the same way, for the same program.
    same = ppo.population_setup([gs[1]] * 4, "feenv", TaskConfig(), PhysicsConfig(), MorphologyConfig())
    assert flat(same[2]) == flat(in_axes)


def test_ring_buffer_keeps_the_last_100_in_order():
    ring, head, count = jnp.zeros(ppo.RING), jnp.int32(95), jnp.int32(95)
    vals = jnp.arange(300.0).reshape(30, 10)
    mask = (jnp.arange(300) % 3 == 0).reshape(30, 10)          # 100 finished episodes
    ring, head, count = ppo._push_ring(ring, head, count, vals, mask)
    assert int(count) == 195 and int(head) == 95
    got = np.roll(np.asarray(ring), -int(head))                 # oldest first
    assert np.array_equal(got, np.arange(0, 300, 3))
    ring2, _, _ = ppo._push_ring(ring, head, count, jnp.arange(450.0), jnp.ones(450, bool))
    assert np.array_equal(np.sort(np.asarray(ring2)), np.arange(350.0, 450.0))


def test_success_and_fuel_are_of_the_same_last_100_episodes_as_f():
    # 100 episodes that missed (return -300, 2 kg each), then an update in
    # which a single episode ended, a capture (return 100, 0.5 kg): the
    # member reports 1 capture in its last 100 episodes, not the 100 % of
    # that update's only ending.
    zeros = ppo.Ended(*[jnp.zeros(ppo.RING)] * 3)
    missed = ppo.Ended(jnp.full((25, 4), -300.0), jnp.zeros((25, 4)), jnp.full((25, 4), 2.0))
    ring, head, count = ppo._push_ring(zeros, jnp.int32(0), jnp.int32(0), missed, jnp.ones((25, 4), bool))
    one = jnp.zeros((4, 8), bool).at[3, 5].set(True)
    caught = ppo.Ended(jnp.full((4, 8), 100.0), jnp.ones((4, 8)), jnp.full((4, 8), 0.5))
    ring, head, count = ppo._push_ring(ring, head, count, caught, one)
    m = ppo.Member(key=None, params=None, opt_state=None, normalizer=None, env_state=None, ring=ring,
                   ring_head=head, ring_count=count, failed=jnp.zeros((), bool), env_steps=jnp.int32(0))
    means = ppo.ended_means(m)
    assert float(means.success) == pytest.approx(0.01) and float(means.fuel) == pytest.approx(1.985)
    assert float(ppo.fitness(m)) == pytest.approx(-296.0) == float(means.ret)
    assert np.isnan(float(ppo.ended_means(m.replace(failed=jnp.ones((), bool))).success))
    assert np.isnan(float(ppo.ended_means(m.replace(ring_count=jnp.int32(0))).fuel))


class _Counter:
    """A stand-in for the pursuit env: an episode is three steps of reward 1
    from a keyed start x; its obs is (x, steps)."""

    @flax.struct.dataclass
    class Sim:
        steps: jax.Array
        x: jax.Array
        wrench: jax.Array

    def reset(self, rng, wrench=None):
        sim = self.Sim(steps=jnp.int32(0), x=jax.random.uniform(rng),
                       wrench=jnp.ones(2) if wrench is None else wrench)
        zero = jnp.float32(0)
        return State(pipeline_state=sim, obs=jnp.stack([sim.x, 0.0]), reward=zero, done=zero,
                     metrics={"success": zero, "fuel_used": zero}, info={"truncation": zero})

    def step(self, state, action):
        sim = state.pipeline_state.replace(steps=state.pipeline_state.steps + 1)
        return state.replace(pipeline_state=sim, obs=jnp.stack([sim.x, sim.steps.astype(jnp.float32)]),
                             reward=jnp.float32(1), done=(sim.steps >= 3).astype(jnp.float32))


def test_auto_reset_restarts_ended_episodes_from_the_start_drawn_ahead():
    env = ppo.AutoReset(_Counter())

    @jax.jit
    def unroll(key):
        s = env.refresh(env.reset(key))
        return s, jax.lax.scan(lambda s, _: (env.step(s, jnp.zeros(3)),) * 2, s, None, length=7)[1]

    s, traj = unroll(jax.random.PRNGKey(0))
    start_x = float(s.info["start_obs"][0])
    assert start_x != float(s.obs[0]) and int(s.info["start_state"].steps) == 0
    steps, x = np.asarray(traj.pipeline_state.steps), np.asarray(traj.pipeline_state.x)
    # Ends after steps 3 and 6 (the third step of each episode), restarting both times from the one start.
    assert list(steps) == [1, 2, 0, 1, 2, 0, 1] and np.allclose(x[2:], start_x)
    assert np.array_equal(np.asarray(traj.obs)[2], np.asarray(s.info["start_obs"]))
    assert list(np.asarray(traj.info["ended_return"])) == [1, 2, 3, 1, 2, 3, 1]
    assert list(np.asarray(traj.info["episode_return"])) == [1, 2, 0, 1, 2, 0, 1]
    # The next refresh draws another start; the sequence is a function of the first key alone.
    s2 = jax.jit(env.refresh)(s)
    assert float(s2.info["start_obs"][0]) != start_x
    assert not np.array_equal(np.asarray(s2.info["reset_key"]), np.asarray(s.info["reset_key"]))
    assert leaves_equal(unroll(jax.random.PRNGKey(0)), (s, traj))


def test_learning_rate_decays_linearly_to_its_end_value():
    cfg = PPOConfig(total_steps=2048, num_envs=64, unroll_length=32, num_epochs=2, num_minibatches=4,
                    learning_rate=1e-3, learning_rate_end=0.0)
    opt = ppo.make_optimizer(cfg)
    params = {"w": jnp.ones(3)}
    state = opt.init(params)
    grads = {"w": jnp.full(3, 0.1)}
    sizes = []
    for _ in range(cfg.num_updates * cfg.num_epochs * cfg.num_minibatches + 1):   # 8 SGD steps, then one more
        upd, state = opt.update(grads, state, params)
        sizes.append(float(jnp.abs(upd["w"][0])))
    # Adam's first step is lr-sized; the schedule reaches 0 at the last SGD step.
    assert sizes[0] == pytest.approx(1e-3, rel=1e-3) and sizes[4] == pytest.approx(0.5e-3, rel=1e-2)
    assert sizes[-1] == 0.0
    from spacemod_mjx import baseline
    with pytest.raises(ValueError, match="learning-rate decay"):
        baseline.brax_kwargs(cfg, 120)
    with pytest.raises(ValueError, match="learning_rate_end"):
        PPOConfig(learning_rate_end=2e-3)


def test_short_run_learns_to_capture():
    # From 5 km instead of 50 the task is learnable in ~40k steps: PPO goes
    # from almost no captures to almost all, and the deterministic policy
    # captures too. (The full 50 km run is scripts/train_ppo.py.)
    task = TaskConfig(start_distance=5_000.0)
    cfg = PPOConfig(num_envs=32, unroll_length=16, num_minibatches=4, num_epochs=4, updates_per_chunk=20,
                    total_steps=32 * 16 * 80)
    g = J.load(GENOMES / "six_thrusters.json")
    res = ppo.train(0, [g], "feenv", cfg, task, PhysicsConfig(), MorphologyConfig(), log=None)
    s = res.curves["success_rate"][0]
    assert np.nanmean(s[:10]) < 0.2 and np.nanmean(s[-10:]) >= 0.7, s
    nets = ppo.make_networks(cfg)
    act = ppo.deterministic_policy(nets, member(res.members.normalizer, 0), member(res.members.params.policy, 0))
    r = policy_io.evaluate(pursuit.for_genome("feenv", g, task), act, 32, seed=1)
    assert r["success_rate"] >= 0.7, r


def test_checkpoint_round_trip_and_eval_cli(tmp_path, capsys):
    gs, env, models, in_axes, bodies, pop = setup()
    m, (c,) = clean()
    res = ppo.Result(members=m, curves={f: getattr(c, f) for f in ("mean_return", "F")},
                     F=np.asarray(ppo.fitness(m)), failed=np.asarray(m.failed), wall=0.0)
    paths = ppo.save_result(tmp_path / "run", res, gs, "feenv", CONFIGS)
    mask = os.umask(0o022)
    os.umask(mask)
    for i, path in enumerate(paths):          # written several at once: each holds its own row
        assert {f.stat().st_mode & 0o777 for f in path.iterdir()} == {0o666 & ~mask}
        ck = policy_io.load_member(path)
        assert J.to_json(ck.genome) == J.to_json(gs[i])
        for a, b in zip(jax.tree_util.tree_leaves(ck.params), jax.tree_util.tree_leaves(member(m.params, i))):
            assert np.array_equal(np.asarray(a), np.asarray(b)), i
    g, conf, act = policy_io.load_policy(paths[0])
    assert conf["ppo"] == CFG and conf["env"] == "feenv" and J.to_json(g) == J.to_json(gs[0])
    obs = jnp.zeros((5, pursuit.OBS_SIZE))
    a = np.asarray(act(obs))
    assert a.shape == (5, 3) and np.all(np.abs(a) <= 1)
    want = ppo.deterministic_policy(pop.networks, member(m.normalizer, 0), member(m.params.policy, 0))(obs)
    assert np.array_equal(a, np.asarray(want))
    assert cli.main(["eval", str(paths[1]), "--episodes", "4", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert set(r) >= {"success_rate", "mean_return", "mean_fuel_used", "mean_capture_time"} and r["episodes"] == 4
    assert sum(r["ended"].values()) == pytest.approx(1.0) and r["ended"]["captured"] == r["success_rate"]
    # A whole output directory flies its four bodies in one program, on the
    # episodes that each checkpoint alone flies; a member may be of the other
    # environment (here one relabelled as MEEnv's, whose evader then flees).
    meta = json.loads((paths[3] / "policy.json").read_text())
    (paths[3] / "policy.json").write_text(json.dumps({**meta, "env": "meenv"}))
    assert cli.main(["eval", str(tmp_path / "run"), "--episodes", "4", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["members"]
    assert [row["member"] for row in rows] == [str(p) for p in paths]
    assert [row["env"] for row in rows] == ["feenv"] * 3 + ["meenv"]
    assert cli.main(["eval", str(paths[3]), "--episodes", "4", "--json"]) == 0
    fled = json.loads(capsys.readouterr().out)
    for row, alone in ((rows[1], r), (rows[3], fled)):
        assert row["ended"] == alone["ended"] and row["episodes"] == 4
        for k in ("mean_return", "mean_fuel_used", "median_closest_failure"):
            assert row[k] == pytest.approx(alone[k], rel=1e-4), k
    assert len({row["mean_fuel_used"] for row in rows}) > 1      # each member flew its own body
    # simulate --policy runs the trained policy, and only on its own body.
    traj = tmp_path / "traj.npz"
    genome_file = tmp_path / "g.json"
    J.save(genome_file, gs[0])
    assert cli.main(["simulate", str(genome_file), "--policy", str(paths[0]), "--steps", "2", "--out", str(traj)]) == 0
    assert np.load(traj)["r_p"].shape == (3, 3)
    other = tmp_path / "other.json"
    J.save(other, gs[1])
    capsys.readouterr()
    assert cli.main(["simulate", str(other), "--policy", str(paths[0]), "--steps", "2", "--out", str(traj)]) == 2
    assert "trained for another body" in capsys.readouterr().err


def test_eval_report_splits_the_episodes_by_how_they_ended():
    # Six episodes: two captures (one with its last drop of fuel), one out of
    # bounds, two ended dry (one at the time limit), one at the limit with fuel left.
    ret = np.array([120.0, 110.0, -150.0, -20.0, -30.0, 5.0])
    succ = np.array([1, 1, 0, 0, 0, 0])
    out = np.array([0, 0, 1, 0, 0, 0])
    empty = np.array([0, 1, 1, 1, 1, 0])
    closest = np.array([500.0, 700.0, 9e4, 1500.0, 2500.0, 4e4])
    r = policy_io.summarize(ret, succ, np.full(6, 1.0), np.full(6, 4000.0), closest, out, empty)
    assert r["success_rate"] == pytest.approx(2 / 6)
    assert r["ended"] == pytest.approx({"captured": 2 / 6, "out_of_bounds": 1 / 6, "tank_empty": 2 / 6,
                                        "time_limit": 1 / 6})
    assert r["median_closest_failure"] == pytest.approx(np.median([9e4, 1500.0, 2500.0, 4e4]))
    won = policy_io.summarize(ret[:2], succ[:2], np.ones(2), np.ones(2), closest[:2], out[:2], empty[:2])
    assert won["median_closest_failure"] is None and won["ended"]["captured"] == 1.0


def test_bad_checkpoints_are_one_line_errors(tmp_path, capsys):
    d = tmp_path / "ck"
    d.mkdir()
    assert cli.main(["eval", str(d)]) == 2
    assert "no policy.json" in capsys.readouterr().err
    for name in ("params.msgpack", "genome.json"):
        (d / name).write_bytes(b"x")
    (d / "policy.json").write_text(json.dumps({"format": "spacemod-policy/0"}))
    assert cli.main(["eval", str(d)]) == 2
    err = capsys.readouterr().err
    assert "format 'spacemod-policy/0'" in err and err.count("\n") == 1
    with pytest.raises(policy_io.PolicyError, match="configs"):
        (d / "policy.json").write_text(json.dumps({"format": policy_io.FORMAT, "env": "feenv", "configs": {}}))
        policy_io.load_member(d)
    assert cli.main(["train", str(tmp_path / "missing.json"), "--out", str(tmp_path / "o")]) == 2
    assert cli.main(["train", str(GENOMES / NAMES[0]), "--ppo.num-envs", "6", "--ppo.num-minibatches", "4"]) == 2


def test_sharded_cli_training_matches_unsharded(sharded_run):
    proc, out = sharded_run
    text, _ = proc.communicate(timeout=240)
    assert proc.returncode == 0, text[-2000:]
    m, _ = clean()
    assert not (out / "member_3").exists()      # the padding member is not saved
    for i in range(3):
        ck = policy_io.load_member(out / f"member_{i}")
        assert ck.env == "feenv" and ck.configs["ppo"] == CFG
        # Not bit-identical: the 4-device program is compiled differently (one
        # member per device), the last bits differ, and four updates of a
        # chaotic rollout amplify them. The parameters stay close.
        a = np.concatenate([np.ravel(x) for x in jax.tree_util.tree_leaves(member(m.params, i))])
        b = np.concatenate([np.ravel(x) for x in jax.tree_util.tree_leaves(ck.params)])
        assert np.linalg.norm(a - b) < 0.05 * np.linalg.norm(a), i
    assert "steps/s" in text


def test_brax_baseline_runs_with_the_same_hyper_parameters():
    # brax's own ppo.train (the benchmark baseline) on one of our bodies, with
    # the jax >= 0.10 shim; it collects exactly our steps per update. As the
    # benchmarks run it: without brax's evaluation passes, which our trainer
    # has no counterpart of (their program compiled twice, 16 and 18 s, in a
    # CPU run of this body without the compile cache).
    from spacemod_mjx import baseline
    kw = baseline.brax_kwargs(CFG, TaskConfig().episode_steps)
    assert kw["batch_size"] * kw["num_minibatches"] * kw["unroll_length"] == CFG.steps_per_update
    env = pursuit.for_genome("feenv", J.load(GENOMES / NAMES[0]))
    act, wall, curve = baseline.train(env, CFG, SEED, num_evals=2, run_evals=False)
    assert curve[-1][0] >= CFG.num_updates * CFG.steps_per_update and wall > 0
    losses = {k: v for k, v in curve[-1][1].items() if k.endswith("loss")}
    assert "training/policy_loss" in losses and np.isfinite(list(losses.values())).all(), curve[-1][1]
    assert np.isfinite(np.asarray(act(jnp.zeros(pursuit.OBS_SIZE)))).all()
    assert not hasattr(jax, "device_put_replicated") or jax.__version_info__ < (0, 10)
