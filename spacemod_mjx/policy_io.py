"""Trained-policy checkpoints and deterministic evaluation.

A checkpoint is a directory::

    policy.json     {"format": "spacemod-policy/5", "env": ..., "configs": {...}, "F": ..., "failed": ...}
    params.msgpack  flax-serialised {"policy", "value", "normalizer"} of one member
    genome.json     the body (spacemod_mjx.genome_json format)
    curve.json      the learning curve, one entry per update

It is written into a temporary sibling and renamed into place, so a reader
never sees half of one. :func:`load_policy` checks every part and raises
:class:`PolicyError` with one line naming the problem.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import os
import shutil
from pathlib import Path
from typing import Sequence

import flax.serialization
import jax
import jax.numpy as jnp
import numpy as np

from spacemod_mjx import genome_json
from spacemod_mjx.config import GenomeConfig, MorphologyConfig, PhysicsConfig, PPOConfig, TaskConfig
from spacemod_mjx.io import move_into_place, staging_dir

FORMAT = "spacemod-policy/5"
"""/5: TaskConfig.plan replaces observe_plan, and MEEnv observes the cheapest
CW plan (/2 moved to the local orbital frame; /1 had 27 inertial observations)."""
CONFIGS = {"ppo": PPOConfig, "task": TaskConfig, "physics": PhysicsConfig, "morphology": MorphologyConfig,
           "genome": GenomeConfig}


class PolicyError(Exception):
    """A checkpoint that cannot be used; the message is one line."""


def _config_json(cfg) -> dict:
    return dataclasses.asdict(cfg)


def _config_from(cls, obj, where: str):
    if not isinstance(obj, dict):
        raise PolicyError(f"{where}: expected an object")
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(obj) - set(names)
    if unknown:
        raise PolicyError(f"{where}: unknown field {sorted(unknown)[0]!r}")
    # JSON has no tuples; the dataclasses use tuples for sequences.
    kw = {k: tuple(v) if isinstance(v, list) else v for k, v in obj.items()}
    try:
        return cls(**kw)
    except (TypeError, ValueError) as e:
        raise PolicyError(f"{where}: {e}") from None


def save_member(path, genome, env_name: str, configs: dict, params, normalizer,
                F: float, failed: bool, curve: dict | None = None) -> None:
    """Write one member's checkpoint directory ``path`` atomically (replacing an old one)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = staging_dir(path.parent, path.name)
    try:
        blob = flax.serialization.to_bytes(jax.device_get(
            {"policy": params.policy, "value": params.value, "normalizer": normalizer}))
        (tmp / "params.msgpack").write_bytes(blob)
        genome_json.save(tmp / "genome.json", genome)
        meta = {"format": FORMAT, "env": env_name, "F": None if not np.isfinite(F) else float(F),
                "failed": bool(failed), "configs": {k: _config_json(v) for k, v in configs.items()}}
        (tmp / "policy.json").write_text(json.dumps(meta, indent=1), encoding="utf-8")
        if curve is not None:
            clean = {k: [None if not np.isfinite(x) else float(x) for x in np.asarray(v, np.float64)]
                     for k, v in curve.items()}
            (tmp / "curve.json").write_text(json.dumps(clean), encoding="utf-8")
        for f in tmp.iterdir():
            with open(f, "rb") as fh:
                os.fsync(fh.fileno())
        move_into_place(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


SAVE_THREADS = 8
"""Checkpoints written at once by :func:`save_trained`, so that a slow disk's
four fsyncs per checkpoint overlap. On a 2-core CPU with a fast disk they
gain nothing: 192 paper-size checkpoints take about 1 s with 1 thread or 8."""


def save_trained(paths: Sequence, rows: Sequence[int], result, members, genomes: Sequence,
                 env_names: Sequence[str], configs: dict) -> None:
    """Write a trained population's members ``rows`` to ``paths`` (one checkpoint each).

    ``result`` has the population's ``F`` [P], ``failed`` [P] and ``curves``
    ({name: [P, U]}); ``members`` its trained parameters and normaliser,
    already on the host (leaves [P, ...]); ``genomes`` and ``env_names`` are
    indexed by row. Each checkpoint stays atomic; the call returns once every
    one is written and raises the first error met.
    """
    def one(path, i):
        take = lambda t: jax.tree_util.tree_map(lambda x: x[i], t)
        save_member(path, genomes[i], env_names[i], configs, take(members.params), take(members.normalizer),
                    float(result.F[i]), bool(result.failed[i]), {k: v[i] for k, v in result.curves.items()})

    if len(paths) != len(rows):
        raise ValueError(f"{len(paths)} paths for {len(rows)} rows")
    with concurrent.futures.ThreadPoolExecutor(max(1, min(SAVE_THREADS, len(rows)))) as pool:
        for f in [pool.submit(one, path, i) for path, i in zip(paths, rows)]:
            f.result()


@dataclasses.dataclass(frozen=True)
class Loaded:
    genome: object
    env: str
    configs: dict
    params: object          # PPONetworkParams
    normalizer: object
    meta: dict


def load_member(path) -> Loaded:
    """Read and validate a checkpoint directory (PolicyError with one line if bad)."""
    from spacemod_mjx import ppo
    from spacemod_mjx.envs import pursuit

    path = Path(path)
    if not path.is_dir():
        raise PolicyError(f"{path}: not a policy directory")
    for name in ("policy.json", "params.msgpack", "genome.json"):
        if not (path / name).is_file():
            raise PolicyError(f"{path}: missing {name} (not a checkpoint written by `spacemod train`)")
    try:
        meta = json.loads((path / "policy.json").read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise PolicyError(f"{path / 'policy.json'}: not valid JSON ({e.msg if hasattr(e, 'msg') else e})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else None
        why = (" (written by an older spacemod whose observations differ; retrain it)"
               if isinstance(got, str) and got.startswith("spacemod-policy/") else "")
        raise PolicyError(f"{path / 'policy.json'}: format {got!r}, expected {FORMAT!r}{why}")
    if meta.get("env") not in pursuit.ENVS:
        raise PolicyError(f"{path / 'policy.json'}: env {meta.get('env')!r} is not one of {', '.join(pursuit.ENVS)}")
    raw = meta.get("configs")
    if not isinstance(raw, dict) or set(raw) != set(CONFIGS):
        raise PolicyError(f"{path / 'policy.json'}: configs must have exactly {', '.join(CONFIGS)}")
    configs = {k: _config_from(cls, raw[k], f"{path / 'policy.json'}: configs.{k}") for k, cls in CONFIGS.items()}
    try:
        genome = genome_json.load(path / "genome.json", configs["genome"])
    except genome_json.GenomeError as e:
        raise PolicyError(str(e)) from None
    nets = ppo.make_networks(configs["ppo"])
    params, norm = ppo.init_params(jax.random.PRNGKey(0), nets)
    template = jax.device_get({"policy": params.policy, "value": params.value, "normalizer": norm})
    try:
        state = flax.serialization.from_bytes(template, (path / "params.msgpack").read_bytes())
    except Exception as e:  # msgpack raises several types; all mean the same to the user
        raise PolicyError(f"{path / 'params.msgpack'}: unreadable parameters ({type(e).__name__})") from None
    for (p, a), b in zip(jax.tree_util.tree_leaves_with_path(template), jax.tree_util.tree_leaves(state)):
        if np.shape(a) != np.shape(b):
            raise PolicyError(f"{path / 'params.msgpack'}: {jax.tree_util.keystr(p)} has shape "
                              f"{np.shape(b)}, expected {np.shape(a)} for hidden_sizes {configs['ppo'].hidden_sizes}")
    from brax.training.agents.ppo.losses import PPONetworkParams
    return Loaded(genome=genome, env=meta["env"], configs=configs,
                  params=PPONetworkParams(policy=state["policy"], value=state["value"]),
                  normalizer=state["normalizer"], meta=meta)


def load_policy(path):
    """(genome, configs, act(obs [..., OBS_SIZE]) -> action [..., 3]) with the deterministic policy."""
    from spacemod_mjx import ppo

    ck = load_member(path)
    act = ppo.deterministic_policy(ppo.make_networks(ck.configs["ppo"]), ck.normalizer, ck.params.policy)
    return ck.genome, {**ck.configs, "env": ck.env}, act


def member_dirs(path) -> list[Path]:
    """The checkpoints under a training output directory, or [path] for one checkpoint."""
    path = Path(path)
    if (path / "policy.json").exists():
        return [path]
    dirs = sorted((d for d in path.glob("member_*") if d.is_dir()), key=lambda d: int(d.name.split("_")[1])
                  if d.name.split("_")[1].isdigit() else 1 << 30)
    if not dirs:
        raise PolicyError(f"{path}: no policy.json and no member_<i> checkpoints")
    return dirs


def episode_outcome(env, control, key):
    """One fresh episode of ``env`` under ``control(state) -> action [3]``.

    Pure and unbatched (vmap it over keys [N, 2]). Returns (return, success,
    fuel used kg, end time s, closest separation m (at any substep), out of
    bounds, tank empty), each [], from the steps up to the episode's end.
    """
    s = env.reset(key)

    def one(c, _):
        s, done, ret, succ, fuel, t, closest, out, empty = c
        s2 = env.step(s, control(s))
        alive = 1.0 - done
        live = lambda new, old: jnp.where(alive > 0, new, old)
        ret = ret + alive * s2.reward
        succ = jnp.maximum(succ, alive * s2.metrics["success"])
        out = jnp.maximum(out, alive * s2.metrics["out_of_bounds"])
        empty = live(env.tank_empty(s2.pipeline_state).astype(jnp.float32), empty)
        closest = live(jnp.minimum(closest, s2.metrics["closest_distance"]), closest)
        return (s2, jnp.maximum(done, s2.done), ret, succ, live(s2.metrics["fuel_used"], fuel),
                live(s2.metrics["time"], t), closest, out, empty), None

    z = jnp.zeros((), jnp.float32)
    init = (s, z, z, z, z, z, s.metrics["closest_distance"], z, z)
    (_, _, *outcome), _ = jax.lax.scan(one, init, None, length=env.task.episode_steps)
    return tuple(outcome)


def summarize(ret, succ, fuel, t, closest, out, empty) -> dict:
    """The eval report of episode outcomes [N] each (from :func:`episode_outcome`).

    ``ended`` splits the episodes by how they ended: captured, out of bounds,
    with an empty tank (whether it then ran to the time limit or stopped
    because the range was opening), or at the time limit with fuel left.
    ``median_closest_failure`` is the median closest approach, m, of the
    episodes that were not captured: how near the misses came."""
    ret, succ, fuel, t, closest, out, empty = (np.asarray(x, np.float64)
                                               for x in (ret, succ, fuel, t, closest, out, empty))
    if not (np.isfinite(ret).all() and np.isfinite(fuel).all()):
        raise FloatingPointError("evaluation produced NaN or inf")
    won, out = succ > 0, (out > 0) & (succ <= 0)
    dry = (empty > 0) & ~won & ~out
    fraction = lambda m: float(m.mean())
    return {"episodes": int(ret.shape[0]), "success_rate": float(won.mean()), "mean_return": float(ret.mean()),
            "mean_fuel_used": float(fuel.mean()),
            "mean_fuel_used_success": float(fuel[won].mean()) if won.any() else None,
            "mean_capture_time": float(t[won].mean()) if won.any() else None,
            "ended": {"captured": fraction(won), "out_of_bounds": fraction(out), "tank_empty": fraction(dry),
                      "time_limit": fraction(~won & ~out & ~dry)},
            "median_closest_failure": float(np.median(closest[~won])) if (~won).any() else None}


def params_outcomes(env, nets, episodes: int, seed: int = 0):
    """outcomes(normalizer, policy_params) -> the :func:`episode_outcome` arrays [episodes]
    of the deterministic policy those parameters give, on the same fresh episodes
    for any parameters (pure; jit or vmap it over members)."""
    from spacemod_mjx import ppo

    keys = jax.random.split(jax.random.PRNGKey(seed), episodes)

    def outcomes(normalizer, policy_params):
        act = ppo.deterministic_policy(nets, normalizer, policy_params)
        return jax.vmap(lambda k: episode_outcome(env, lambda s: act(s.obs), k))(keys)
    return outcomes


def evaluate(env, act, episodes: int, seed: int = 0) -> dict:
    """Fresh episodes of ``env`` under the deterministic ``act(obs)``: success rate, return, fuel, capture time."""
    keys = jax.random.split(jax.random.PRNGKey(seed), episodes)
    run = jax.jit(jax.vmap(lambda k: episode_outcome(env, lambda s: act(s.obs), k)))
    return summarize(*run(keys))


def evaluate_checkpoints(checkpoints: Sequence[Loaded], episodes: int, seed: int = 0) -> list[dict]:
    """The :func:`evaluate` report of each checkpoint, on the same fresh episodes.

    Checkpoints of the same configs run as one compiled program, their
    bodies (of either environment) batched as the trainer batches a
    population. One program per checkpoint compiles an episode for every
    body: 16 checkpoints of 256 episodes each had not finished after 420 s
    on an H100.

    The batched program rounds differently from :func:`evaluate`'s, and over
    120 steps of orbit in float32 a near miss can turn into a capture or
    back: of the 256 episodes of one checkpoint, one ended otherwise. So a
    report can differ from :func:`evaluate`'s of the same checkpoint by an
    episode or two.
    """
    from spacemod_mjx import ppo

    groups: dict = {}
    for i, ck in enumerate(checkpoints):
        groups.setdefault(repr(sorted(ck.configs.items())), []).append(i)
    stack = lambda trees: jax.tree_util.tree_map(lambda *x: jnp.stack(x), *trees)
    reports: list = [None] * len(checkpoints)
    for idx in groups.values():
        cks = [checkpoints[i] for i in idx]
        conf = cks[0].configs
        env, models, in_axes, bodies = ppo.population_setup([ck.genome for ck in cks], [ck.env for ck in cks],
                                                            conf["task"], conf["physics"], conf["morphology"])
        batch = population_reports(env, models, in_axes, bodies, ppo.make_networks(conf["ppo"]),
                                   stack([ck.normalizer for ck in cks]), stack([ck.params.policy for ck in cks]),
                                   episodes, seed)
        for i, r in zip(idx, batch):
            reports[i] = r
    return reports


def population_outcomes(env, models, in_axes, bodies, nets, normalizers, policies, episodes: int,
                        seed: int = 0) -> list[np.ndarray]:
    """The :func:`episode_outcome` arrays [P, episodes] of each of P members of
    a population, on the same fresh episodes, in one compiled program.

    ``env, models, in_axes, bodies`` as ``ppo.population_setup`` gives them
    (bodies [P]); ``normalizers`` and ``policies``: the members' normalizer
    and policy parameters, stacked [P, ...].
    """
    def member(model, body, normalizer, policy_params):       # each outcome [episodes]
        return params_outcomes(env.with_morphology(model, body), nets, episodes, seed)(normalizer, policy_params)

    run = jax.jit(jax.vmap(member, in_axes=(in_axes, 0, 0, 0)))
    return [np.asarray(x) for x in run(models, bodies, normalizers, policies)]


def population_reports(*args, **kwargs) -> list[dict]:
    """The :func:`evaluate` report of each member: :func:`population_outcomes`, summarized."""
    outs = population_outcomes(*args, **kwargs)
    return [summarize(*(x[j] for x in outs)) for j in range(outs[0].shape[0])]
