"""Training a run's final best body again: several trainings from scratch, in one program.

A run's final best fitness holds one PPO training's draw of its reward F: the
best of every training its best designs got, as the loop trains every child
afresh and keeps the best (docs/evolution.md). Training the genome again K
times with the run's own configs measures the body apart from that draw; and
of those K trainings, the one of the highest F (a figure of its own training
episodes) is a policy for the body that was not picked on the episodes it is
then evaluated on.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Sequence

import jax
import numpy as np

from spacemod_mjx import canonical, evolve, genome_json, policy_io, ppo, report

SHARED = ("ppo", "task", "physics", "morphology")
"""Configs that all bodies trained in one program must share."""


@dataclasses.dataclass
class Best:
    """A run's final best individual: its run, record and genome, and the F
    of every training the run gave its design (the same canonical form; the
    record's own among them)."""

    run: report.Run
    record: dict
    genome: object
    design_F: list

    @property
    def name(self) -> str:
        return f"{self.run.cfg.env}/{self.run.path.name}"


def best_of(run: report.Run) -> Best:
    """``run``'s final best individual (the one its best/ holds), or RunError if none finished training."""
    rec = run.best()
    if rec["fitness"] is None:
        raise evolve.RunError(f"{run.path}: no individual of the final population finished its training")
    g = genome_json.from_json(rec["genome"], run.cfg.genome)
    key = canonical.canonical_hash(g)
    same = [r["F"] for r in run.records if r["F"] is not None
            and canonical.canonical_hash(genome_json.from_json(r["genome"], run.cfg.genome)) == key]
    return Best(run, rec, g, same)


def shared_configs(bests: Sequence[Best]) -> dict:
    """The SHARED configs of the bodies' runs, which must be equal, or RunError naming the first that differs."""
    first = bests[0].run.cfg
    for b in bests[1:]:
        for name in SHARED:
            if getattr(b.run.cfg, name) != getattr(first, name):
                raise evolve.RunError(f"{b.run.path}: its {name} config differs from {bests[0].run.path}'s; "
                                      "retrain runs of different configs separately")
    return {name: getattr(first, name) for name in SHARED}


def members_of(bests: Sequence[Best], trainings: int) -> tuple[list, list[str]]:
    """(genomes, environment names) [B * trainings]: body i's trainings are rows i*K .. i*K + K - 1."""
    return ([b.genome for b in bests for _ in range(trainings)],
            [b.run.cfg.env for b in bests for _ in range(trainings)])


def train(seed: int, bests: Sequence[Best], trainings: int, configs: dict,
          log: Callable[[str], None] | None = print) -> ppo.Result:
    """Train every body ``trainings`` times from scratch (rows as :func:`members_of`; member
    i's key is ``ppo.member_keys(seed, P)[i]``)."""
    genomes, envs = members_of(bests, trainings)
    return ppo.train(seed, genomes, envs, configs["ppo"], configs["task"], configs["physics"],
                     configs["morphology"], log=log, shard=True)


def evaluate(result: ppo.Result, bests: Sequence[Best], trainings: int, configs: dict, episodes: int,
             seed: int) -> list[dict | None]:
    """Each trained member's eval report on ``episodes`` fresh episodes (the
    same for all; None where its training failed), in one program."""
    genomes, envs = members_of(bests, trainings)
    env, models, in_axes, bodies = ppo.population_setup(genomes, envs, configs["task"], configs["physics"],
                                                        configs["morphology"])
    # Only the policies travel: a member's whole state holds its training envs too.
    normalizers, policies = jax.device_get((result.members.normalizer, result.members.params.policy))
    outs = policy_io.population_outcomes(env, models, in_axes, bodies, ppo.make_networks(configs["ppo"]),
                                         normalizers, policies, episodes, seed)
    return [None if result.failed[j] else policy_io.summarize(*(x[j] for x in outs)) for j in range(len(genomes))]


def kept(F: np.ndarray) -> int | None:
    """The training to keep of F [K]: the highest finite F, None if every training failed."""
    F = np.asarray(F, np.float64)
    return int(np.argmax(np.where(np.isfinite(F), F, -np.inf))) if np.isfinite(F).any() else None
