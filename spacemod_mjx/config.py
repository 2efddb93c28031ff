"""Frozen configuration dataclasses.

Every value the paper leaves unstated has a default here with the reason beside
it. The command line parses these same dataclasses (see ``cli.py``), so there is
one list of options, not two.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class GenomeConfig:
    """Bounds and switches of the design space (docs/genome-format.md)."""

    max_modules: int = 16
    """Rule 8: slots in the fixed-size array form, so a batched template has one size (the paper's Fig. 1 body has 11)."""

    plume_rule: bool = True
    """Rule 7: the cell in front of every nozzle must be empty."""

    single_control: bool = True
    """Rule 1: the root is the only control module; off allows more (the paper's "at least one")."""

    def __post_init__(self):
        if not isinstance(self.max_modules, int) or not 2 <= self.max_modules <= 64:
            raise ValueError(f"max_modules must be an integer in 2..64, got {self.max_modules!r}")


@dataclasses.dataclass(frozen=True)
class MorphologyConfig:
    """Physical constants of a module (paper Table 1) and the cost model."""

    module_mass: float = 10.0
    """k in Table 1, kg per module."""

    module_edge: float = 0.3
    """Cube edge in metres. Not in the paper. 0.3 m puts a 10 kg module at about
    370 kg/m^3, the bulk density of small spacecraft, and keeps an 11-module
    body near 1 m across, the scale of the paper's Fig. 1."""

    thrust: float = 50.0
    """T_s in Table 1: maximum force of one propulsion module, N."""

    costs: tuple[float, float, float, float, float] = (0.0, 1.0, 2.0, 3.0, 0.5)
    """c_i per module type (control, auxiliary, energy, propulsion, connector).
    Not in the paper. The control module is mandatory and unique, so its cost
    cannot change a ranking and is 0. A connector is a passive structure (0.5);
    an auxiliary module carries payload electronics (1); an energy module holds
    a pressurised tank (2); a propulsion module is a thruster with valves, the
    most expensive item (3). Only ratios matter once w3 weighs f_m."""

    def __post_init__(self):
        for name in ("module_mass", "module_edge", "thrust"):
            value = getattr(self, name)
            if not value > 0:
                raise ValueError(f"{name} must be positive, got {value!r}")
        if len(self.costs) != 5 or any(c < 0 for c in self.costs):
            raise ValueError(f"costs must be 5 non-negative numbers, got {self.costs!r}")


@dataclasses.dataclass(frozen=True)
class OperatorConfig:
    """Variation operators (paper section 3.1, Table 2)."""

    crossover_rate: float = 0.8
    mutation_rate: float = 0.5
    max_attempts: int = 200
    """A child that breaks a rule is bred again from the same parents, at most
    this many times. An attempt that applies neither operator copies the first
    parent, so with the paper's rates at least one attempt in ten succeeds and
    200 fails with probability below 1e-9."""

    def __post_init__(self):
        for name in ("crossover_rate", "mutation_rate"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value!r}")
        if not isinstance(self.max_attempts, int) or self.max_attempts < 1:
            raise ValueError(f"max_attempts must be a positive integer, got {self.max_attempts!r}")
