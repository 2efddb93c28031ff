"""Several processes running one evolution (or sweep), through ``jax.distributed``.

Every process runs the same host program: the same seeds give it the same
genomes, so each builds the same population arrays, and the population axis
is sharded over the devices of all processes (``ppo.train(shard=True)``).
Results are gathered to every process (a collective, so all of them take
part), and only process 0 writes the run directory; on ``--resume`` every
process reads it, so the processes need a shared folder, as one host or a
cluster file system gives.

Launch one process per host (or per GPU group), all with the same flags but
``--cluster.process-id``:

    spacemod evolve --preset paper --out runs/p --cluster.coordinator host0:12355 \\
        --cluster.num-processes 2 --cluster.process-id 0     # on host0
    ...  --cluster.process-id 1                               # on host1
"""

from __future__ import annotations

import jax
import numpy as np

from spacemod_mjx.config import ClusterConfig


def initialize(cfg: ClusterConfig) -> None:
    """Join the cluster; a no-op for one process. Must come before any JAX
    array exists (importing most of this package makes some), since it
    decides which devices the backends see."""
    if cfg.num_processes == 1:
        return
    from jax._src import xla_bridge

    if xla_bridge.backends_are_initialized():
        raise RuntimeError("cluster.initialize must run before JAX's backends start")
    # Collectives between CPU processes (tests, CPU clusters) need gloo; GPUs use NCCL regardless.
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address=cfg.coordinator, num_processes=cfg.num_processes,
                               process_id=cfg.process_id)


def is_writer() -> bool:
    """Whether this process writes results (process 0 of the cluster)."""
    return jax.process_index() == 0


def to_host(tree):
    """Numpy copies of a pytree of arrays, gathered from every process where
    an array is not all here. Collective when there are several processes:
    call it from all of them, in the same order."""
    def one(x):
        if isinstance(x, jax.Array) and not x.is_fully_addressable:
            from jax.experimental import multihost_utils

            return np.asarray(multihost_utils.process_allgather(x, tiled=True))
        return np.asarray(x)
    return jax.tree_util.tree_map(one, tree)
