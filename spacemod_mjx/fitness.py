"""The comprehensive morphological assessment MA (paper section 3.2)."""

from __future__ import annotations

import jax.numpy as jnp

from spacemod_mjx.config import FitnessConfig


def assessment(f_s, f_c, f_m, reward, cfg: FitnessConfig = FitnessConfig()):
    """MA for arrays of any (matching) shape. A NaN reward (failed training) gives -inf."""
    ma = cfg.w_symmetry * f_s - cfg.w_centrality * f_c - cfg.w_cost * f_m + cfg.w_reward * reward
    return jnp.where(jnp.isnan(reward), -jnp.inf, ma)


def objectives(f_s, f_c, f_m, reward):
    """NSGA-II objectives, all maximised: (F, -f_m, f_s, -f_c) -> [..., 4]."""
    return jnp.stack([jnp.where(jnp.isnan(reward), -jnp.inf, reward), -f_m, f_s, -f_c], axis=-1)
