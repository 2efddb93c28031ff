"""Frozen configuration dataclasses.

Every value the paper leaves unstated has a default here with the reason beside
it. The command line parses these same dataclasses (see ``cli.py``), so there is
one list of options, not two.
"""

from __future__ import annotations

import dataclasses
from typing import Literal


@dataclasses.dataclass(frozen=True)
class GenomeConfig:
    """Bounds and switches of the design space (docs/genome-format.md)."""

    max_modules: int = 16
    """Rule 8: slots in the fixed-size array form, so a batched template has one size (the paper's Fig. 1 body has 11)."""

    plume_rule: bool = True
    """Rule 7: the cell in front of every nozzle must be empty."""

    single_control: bool = True
    """Rule 1: the root is the only control module; off allows more (the paper's "at least one")."""

    require_propulsion: bool = False
    """Rule 9 (ours, off by default): at least one propulsion module. A body
    that cannot thrust cannot pursue, yet its symmetry and small cost can
    outscore bodies that try and miss, and at the paper preset EGA and
    GA+PPO settled on such bodies in two of three MEEnv seeds
    (results/README.md). On, the search never proposes one."""

    def __post_init__(self):
        if not isinstance(self.max_modules, int) or not 2 <= self.max_modules <= 64:
            raise ValueError(f"max_modules must be an integer in 2..64, got {self.max_modules!r}")
        if self.require_propulsion and self.max_modules < 4:
            # control, auxiliary (rule 2), and an energy module to carry the thruster (rule 3)
            raise ValueError(f"require_propulsion needs max_modules >= 4, got {self.max_modules}")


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


DYNAMICS = ("rigid", "paper")
"""The values of PhysicsConfig.dynamics."""


@dataclasses.dataclass(frozen=True)
class PhysicsConfig:
    """Orbital and rigid-body simulation (paper Table 1 and our stated choices)."""

    dynamics: str = "rigid"
    """"rigid": thrusters at their real positions, off-centre thrust makes torque,
    attitude held by reaction wheels. "paper": translation only, per-axis bound
    T_s * max(q+, q-), as in the paper."""

    guidance_frame: str = "lvlh"
    """Axes of the thrust demand and of the attitude the wheels hold. "lvlh":
    the reference point's radial / along-track / orbit-normal frame, turning
    once per orbit, the usual choice for rendezvous: the relative motion looks
    the same in it for every orbit plane, and a body whose thrusters point only
    some ways keeps them pointing the same way relative to the orbit. "inertial":
    fixed ECI axes (used by the physics tests)."""

    orbit_radius: float = 6_971_393.0
    """R in Table 1, m: radius of the evader's circular orbit (about 600 km altitude)."""

    control_interval: float = 100.0
    """p in Table 1, s: one action per interval."""

    burn_time: float = 10.0
    """s of thrust at the start of each interval, then coast. Not in the paper,
    which calls its thrust impulsive. 10 s is short against the 5,800 s orbit,
    so a burn is near-impulsive, yet long enough for the wheels to hold
    attitude through it; at 50 N it spends 500 N s, so one energy module's
    1,198 N s lasts a little over two full burns of one thruster."""

    burn_substeps: int = 20
    """Physics substeps during the burn (dt = burn_time / burn_substeps). Each
    one re-allocates the thrust to the current attitude (the forces come from
    the wrench matrix, physics.actuator_wrench), and is also how quickly the
    thrust interlock reacts."""

    coast_substeps: int = 45
    """Physics substeps during the coast (dt = (p - burn_time) / coast_substeps).
    Only the wheels act. 2 s keeps the translation error far below a metre
    per orbit (see tests/test_physics.py; 10 s still does), and is the
    longest step at which the wheel law sampled once per substep stays stable
    (see wheel_law_step)."""

    substep_unroll: int = 5
    """Physics substeps per iteration of the compiled substep loop where the
    inner loops are unrolled (GPUs, see loops.py); the CPU always runs one.
    Only how the loop is compiled: the arithmetic and the results are the
    same. Each iteration costs a fixed launch and trip-count check on a GPU:
    at 5 (4 + 9 iterations per control step instead of 20 + 45) a PPO update
    of 16 bodies x 256 envs took 35.0 ms against 43.0 ms at 1 on one H100, in
    one call. A paper run's first generation compiles about 37 s longer at 5,
    so unrolling pays from about its 19th generation on; 10 was slower than 5
    (BENCHMARKS.md)."""

    rotation_dt: float = 0.25
    """s, the longest step of the rotation integrator; each physics substep is
    split into as many as it needs. The GPU's latency follows the number of
    these steps, not of the substeps (BENCHMARKS.md). At 0.25 s the splitting
    of attitude.py is at least as accurate for random module bodies, coasting
    or under torque, as the three-axis splitting it replaced was at 0.125 s;
    0.5 s matches that only in the median of a coast (docs/physics.md).
    Faster tumbling stays bounded (|L| is conserved exactly) but loses
    accuracy."""

    coast_rotation_dt: float | None = 1.0
    """s, the longest rotation step during the coast; None: rotation_dt.
    While the wheels hold the attitude the rates are small (at 0.05 rad/s a
    1 s step errs by about 1e-5 rad over a coast), so the coast, 90 % of an
    interval, takes 90 steps instead of 360, and the GPU's control step is
    1.8x faster (docs/physics.md#rotation, BENCHMARKS.md). A body that
    tumbles in the coast (its wheels saturated) keeps its angular momentum
    exactly but loses the phase of the tumble sooner."""

    thrust_inhibit_angle: float = 0.35
    """rad. Thrust is cut while the attitude error exceeds this, as flight
    software does, so that a body its wheels cannot hold does not fire into a
    tumble for a whole burn. Not in the paper. Set it above pi to disable."""

    specific_impulse: float = 260.0
    """I_sp in Table 1, s."""

    fuel_per_energy_module: float = 0.47
    """m_f in Table 1, kg of propellant per energy module."""

    evader_mass: float = 150.0
    """m_e in Table 1, kg."""

    evader_thrust: float = 100.0
    """T_maxe in Table 1, N: the maneuvering evader's thrust (MEEnv)."""

    evader_impulse: float = 2 * 260.0 * 9.80665 * 0.47
    """N s of propellant the maneuvering evader may spend (MEEnv). Not in the
    paper. Unlimited, its 100 N for every burn would add 6.7 m/s per interval
    forever, more delta-v than any pursuer's tank holds, and no body could
    succeed. The default is two of the paper's energy modules (2,396 N s,
    16 m/s on 150 kg): half of what the Fig. 1 body carries per kilogram."""

    evader_radius: float = 0.5
    """m, radius of the evader's sphere; visual only (it is a point mass)."""

    wheel_torque: float = 1.0
    """N m per body axis, the reaction wheels' saturation torque. Not in the
    paper. 1 N m is the large-wheel end of what 100-200 kg spacecraft fly: it
    holds a 50 N thruster whose line of action misses the centre of mass by
    2 cm, so near-symmetric bodies can thrust and lopsided ones cannot."""

    attitude_bandwidth: float = 0.5
    """rad/s, natural frequency of the PD attitude law (critically damped);
    the gains scale with each body's inertia."""

    attitude_control: bool = True
    """Off leaves the body torque-free apart from its thrusters."""

    wheel_law_step: str = "substep"
    """When the wheels' PD law is evaluated. "substep": once per physics
    substep, its torque held through it, which is stable only while
    attitude_bandwidth x substep stays below about 1 (the 2 s coast substeps
    are at that edge; 3 s ones lose the LVLH attitude, see
    scripts/substep_accuracy.py). "rotation": at the start of every step of
    the rotation integrator (at most rotation_dt), so that the substep
    counts need only follow the translation's accuracy."""

    gravity: bool = True
    """Off removes the Earth's differential gravity (for checking thrust alone)."""

    def __post_init__(self):
        if self.dynamics not in DYNAMICS:
            raise ValueError(f"dynamics must be {' or '.join(map(repr, DYNAMICS))}, got {self.dynamics!r}")
        if self.wheel_law_step not in ("substep", "rotation"):
            raise ValueError(f"wheel_law_step must be 'substep' or 'rotation', got {self.wheel_law_step!r}")
        if self.guidance_frame not in ("lvlh", "inertial"):
            raise ValueError(f"guidance_frame must be 'lvlh' or 'inertial', got {self.guidance_frame!r}")
        for name in ("orbit_radius", "control_interval", "specific_impulse", "evader_mass",
                     "evader_radius", "attitude_bandwidth"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        for name in ("fuel_per_energy_module", "evader_thrust", "wheel_torque", "evader_impulse"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)!r}")
        if not 0 < self.burn_time < self.control_interval:
            raise ValueError(f"burn_time must be in (0, control_interval), got {self.burn_time!r}")
        if not self.thrust_inhibit_angle > 0:
            raise ValueError(f"thrust_inhibit_angle must be positive, got {self.thrust_inhibit_angle!r}")
        if not self.rotation_dt > 0:
            raise ValueError(f"rotation_dt must be positive, got {self.rotation_dt!r}")
        if self.coast_rotation_dt is not None and not self.coast_rotation_dt > 0:
            raise ValueError(f"coast_rotation_dt must be positive or None, got {self.coast_rotation_dt!r}")
        for name in ("burn_substeps", "coast_substeps", "substep_unroll"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 1:
                raise ValueError(f"{name} must be a positive integer, got {getattr(self, name)!r}")


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """The pursuit-evasion task (paper sections 2.2, 3.4, Table 1) and our choices."""

    start_distance: float = 50_000.0
    """d_p in Table 1, m: the pursuer starts this far from the evader."""

    start_velocity: str = "drift_free"
    """Pursuer's initial relative velocity: "drift_free" (Clohessy-Wiltshire,
    no secular drift; see scenario.py) or "match" (the evader's velocity)."""

    d_safe: float = 100.0
    """Table 1, m: inner radius of the success shell."""

    d_work: float = 1_000.0
    """Table 1, m: outer radius of the success shell."""

    success_reward: float = 100.0
    """r_success (paper eq. 17)."""

    boundary_penalty: float = 150.0
    """r_b (paper eq. 18)."""

    w_distance: float = 2e-3
    """omega_1 per metre of closing (Delta d, measured as ``shaping`` says). Not
    in the paper. Closing the whole 50 km then earns about 100, the same as the
    success bonus, so the shaping guides without drowning the goal."""

    shaping: str = "predicted_miss"
    """What Delta d measures. "distance": the separation, as in the paper.
    "predicted_miss": the closest approach over the next shaping_horizon s if
    neither body thrusted from now on, under the full differential gravity
    (orbit.coast_closest_point; the linear Clohessy-Wiltshire prediction errs
    by kilometres on 50 km intercepts). Both telescope: over an episode
    they sum to w_distance times the start value minus the end value. The
    start is the task's, so what a policy changes is the end value: besides
    guiding each step, the shaping charges w_distance per metre of where a
    failed episode ends, which can outweigh the success bonus (a coast-law
    failure on paper_fig1 ends some 200 km off, -390; docs/learning.md).
    The two differ in when a burn is paid for. With the separation, a burn
    that puts the pursuer on a collision course an hour ahead earns almost
    nothing in the step it is made, while the free relative orbit swings the
    separation by kilometres per step either way; the predicted miss pays for
    the burn at once. See docs/task.md for the measured effect."""

    shaping_zero_at_end: bool = False
    """False: the last step pays w_distance (m_before - m_after) like any
    other, so the shaping sums to w_distance (start value - end value) and
    charges a failed episode for where it ends. True: the distance counts as
    0 after the last step (success, bounds, empty tank or time limit), the
    potential-based form (Ng et al. 1999): every episode's shaping then sums
    to w_distance times its start value, the same for any policy, and the
    return ranks episodes by capture, bounds and fuel alone. The time limit
    is a truncation to the learner (it bootstraps), so there the refund only
    changes the reported return."""

    shaping_discount: float = 1.0
    """gamma in Delta d = m_before - gamma m_after. 1: the plain difference.
    The learner maximises a return discounted by its own factor (PPO's
    discounting, 0.98 by default); only with the same gamma does the shaping
    sum, over every stretch of an episode, to a difference of end values and
    so leave the best policy unchanged. With gamma = 1 under the default 0.98
    learner each step also carries -(1 - 0.98) w_distance m_after, a charge for
    being far that grows with the miss (about -8 a step at 200 km). Below 1 the undiscounted
    return gains w_distance (1 - gamma) times the summed distances."""

    shaping_horizon: float = 6_000.0
    """s, a little more than one orbit: every free relative orbit passes its
    closest point within it."""

    shaping_samples: int = 61
    """Times sampled over the horizon: 100 s apart, also the RK4 step of the
    coast prediction (under 10 m of error at 50 km). Between samples the
    closest approach is placed along the relative velocity."""

    shaping_scale: float = 0.0
    """m. 0: the shaping pays w_distance per metre everywhere. Above 0 it pays
    for s log(1 + d / s) instead, w_distance per metre near the evader and
    less far away, so the last kilometres weigh as much as the first tens."""

    w_thrust: float = 0.05
    """omega_2 per newton of |u_p|, the pursuer's mean thrust during the burn.
    Not in the paper. A full burn of one 50 N thruster costs 2.5; spending a
    3-energy-module tank (3,595 N s) costs 18, a fifth of the success bonus, so
    fuel matters without making doing nothing the best policy."""

    action_deadband: float = 0.05
    """Per action axis, |a| below this fires nothing, and above it the demand
    is (|a| - deadband) / (1 - deadband), so full thrust stays at |a| = 1. 0
    is the paper's u = T_max a. A policy's output is never exactly zero: a
    trained one idles at a few percent of thrust on every axis in every step,
    which over an episode is a large part of a tank. A deadband of 0.05 lets
    the deterministic policy coast, while exploration noise (std 0.3) still
    fires almost every step; it raised the capture rate and cut fuel use by a
    third in our runs (docs/learning.md). Wider ones (0.2) made coasting so
    easy that PPO learned nothing else."""

    plan: str | None = None
    """What observation entries 34:37 hold: the velocity to gain for a CW
    transfer onto the evader (reference.velocity_to_gain), the CW law's
    plan. "fixed": arriving 4,200 s after the start, the law's own
    plan. "cheapest": arriving at whichever of 1,800, 2,400, ..., 7,200 s
    after the start needs the least delta-v now, so that the plan follows an
    evader that has fled instead of holding to the first arrival time. "off":
    zeros, with the same layout and policy format. "coast": the smallest
    velocity change that puts the pursuer's coast, under the full gravity,
    through the evader at any time 600 s or more ahead
    (reference.velocity_to_gain_on_track). None: "fixed" in FEEnv,
    "cheapest" in MEEnv. Measured (docs/learning.md, six_thrusters, 800k
    steps): in FEEnv the fixed plan took capture from 83 % to 91-99 %; in
    MEEnv the fixed plan lowered capture (its arrival costs the whole tank
    once the evader has fled), and the cheapest one raised it."""

    base_law: str = "off"
    """"off": the action is the thrust demand, as in the paper. "coast": the
    action is added to the demand of the coast law of reference.py, which
    captures on its own (a residual policy): PPO starts from a controller
    that intercepts and learns what this body does better, in fuel and in
    the burns its thrusters and wheels can make. The law reads its intercept
    from the observation, so the plan is "coast" (unset, or set to it)."""

    train_start_distance_min: float = 0.0
    """m. 0: training episodes start at start_distance, like every other
    episode. Above 0, training episodes (only those) start at a distance drawn
    log-uniformly between this and start_distance, a curriculum: near starts
    are captured early in training, and what is learnt there carries over to
    the far ones. Evaluation always starts at start_distance."""

    action_exponent: float = 1.0
    """Per action axis, the demand is sign(a) |a|^p (after the deadband). 1 is
    the paper's u = T_max a. Above 1 the same Gaussian exploration noise about
    a = 0 fires far less (at p = 3, a noise of 0.3 fires 3% of full thrust
    rather than 23%) while |a| = 1 is still full thrust, and small corrections
    get a finer scale."""

    boundary_margin: float = 75_000.0
    """b_min = R - margin and b_max = R + margin on |r_p|, m. Not in the paper.
    The pursuer starts up to 50 km off the reference radius and its drift-free
    orbit keeps that radial offset; 75 km ends only episodes that run away."""

    episode_steps: int = 120
    """Control intervals per episode (120 x 100 s = 2 orbits). Not in the paper.
    Two orbits let the relative-orbit dynamics do part of the work, so the
    paper's fuel suffices (one orbit costs about twice the delta-v)."""

    end_when_spent: bool = True
    """End the episode, with no penalty, once the fuel is gone and the range is
    opening: nothing the policy does can change the outcome then. Off, PPO
    does not learn MEEnv (docs/learning.md, "The free ending of a spent
    episode")."""

    spent_end_needs_fuel: bool = False
    """With end_when_spent, only a body that carried fuel ends its episode
    that way. A body without an energy module has an empty tank from the
    start, and in MEEnv, where the range opens at once, the free ending stops
    every episode at its first step, a return of about -19 against -200 to
    -300 for most bodies that try and miss: an evolution then favours bodies
    that carry nothing (results/residual_sweep/). On, such a body drifts to
    the time limit like one with fuel and no thruster; a body with fuel is
    unaffected. Off by default: every run so far ran without it."""

    def __post_init__(self):
        for name in ("start_distance", "d_work", "boundary_margin"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if self.shaping not in ("distance", "predicted_miss"):
            raise ValueError(f"shaping must be 'distance' or 'predicted_miss', got {self.shaping!r}")
        if not 0 <= self.train_start_distance_min <= self.start_distance:
            raise ValueError(f"train_start_distance_min must be in [0, start_distance], "
                             f"got {self.train_start_distance_min!r}")
        if not 1 <= self.action_exponent <= 5:
            raise ValueError(f"action_exponent must be in [1, 5], got {self.action_exponent!r}")
        if not 0 <= self.action_deadband < 1:
            raise ValueError(f"action_deadband must be in [0, 1), got {self.action_deadband!r}")
        if not 0 < self.shaping_discount <= 1:
            raise ValueError(f"shaping_discount must be in (0, 1], got {self.shaping_discount!r}")
        if not self.shaping_scale >= 0:
            raise ValueError(f"shaping_scale must be non-negative, got {self.shaping_scale!r}")
        if self.plan not in (None, "off", "fixed", "cheapest", "coast"):
            raise ValueError(f"plan must be null, 'off', 'fixed', 'cheapest' or 'coast', got {self.plan!r}")
        if self.base_law not in ("off", "coast"):
            raise ValueError(f"base_law must be 'off' or 'coast', got {self.base_law!r}")
        if self.base_law == "coast" and self.plan not in (None, "coast"):
            raise ValueError(f"base_law 'coast' reads the coast plan from the observation; plan must be "
                             f"'coast' or null, got {self.plan!r}")
        if not self.shaping_horizon > 0 or not isinstance(self.shaping_samples, int) or self.shaping_samples < 2:
            raise ValueError("need shaping_horizon > 0 and an integer shaping_samples >= 2")
        if not 0 <= self.d_safe < self.d_work:
            raise ValueError(f"need 0 <= d_safe < d_work, got {self.d_safe!r}, {self.d_work!r}")
        if not isinstance(self.episode_steps, int) or self.episode_steps < 1:
            raise ValueError(f"episode_steps must be a positive integer, got {self.episode_steps!r}")
        if self.start_velocity not in ("drift_free", "match"):
            raise ValueError(f"start_velocity must be 'drift_free' or 'match', got {self.start_velocity!r}")


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """PPO for every member of a population (spacemod_mjx/ppo.py, docs/learning.md).

    Paper Table 2 gives 800,000 steps, learning rate 1e-3, 10 epochs and batch
    2048. We read "batch" as the transitions collected per update (the rollout
    buffer, as in Stable-Baselines' n_steps), so num_envs x unroll_length =
    512 x 4 = 2048, and split it into 4 minibatches of 512 for the 10 epochs.
    The split of the 2048 is ours. An update's unroll_length control steps
    run one after another and the 512 envs side by side, and on a GPU a
    control step costs nearly the same at any width, so the chain sets the
    time: 16 bodies x 512 x 4 update in 20.9 ms against 35.2 ms for 256 x 8
    (1.56M against 932k env steps/s with learning, one H100, the same call;
    ``python scripts/profile_update.py --population 16 --parts chunk
    --envs 512 --unroll-length 4``, results/profile_chunk_h100_512x4.json),
    and 256 x 8 had already taken a quarter of the time of 64 x 32. Each
    halving of the chain learns as well: 256 x 8 against 64 x 32 on MEEnv's
    six-thruster body, seeds 0-2, 83.2 / 85.5 / 80.1 % eval success against
    81.2 / 73.4 / 91.8 %, and FEEnv seed 0 98.4 against 98.8 %; 512 x 4
    against 256 x 8 on MEEnv seeds 0-15, 85.4 +- 1.8 % against 85.1 +- 2.1
    %, paired p = 0.85, on 8 % less fuel (docs/learning.md). Results made
    before 512 x 4 became the default (the 256 x 8 ones) say so beside
    their commands, which then carry ``--ppo.num-envs 256
    --ppo.unroll-length 8``. Halving the minibatches instead (2 of 1024)
    halves the capture rate. The other
    values are ours (the paper does not state them):

    - discounting 0.98: a capture takes 40-100 steps, and 0.98^35 = 0.5
      still shows the +100 bonus well before it. Against 0.99 it raised
      MEEnv's capture on the six-thruster body from 74.9 to 84.8 % (means of
      seeds 0-17; paired difference 10.0 +- 2.4 points) on less fuel, and
      FEEnv's from 93.7 to 95.7 % (seeds 0-2; docs/learning.md, "The
      discount"); 0.995 did worse.
    - gae_lambda 0.95, clipping_epsilon 0.2: the usual PPO values.
    - reward_scaling 0.01: returns of +-100 become +-1, a scale the 64-unit
      value network with learning rate 1e-3 fits without huge gradients.
    - entropy_cost 1e-3: a little exploration pressure; the shaping
      (2e-3 per metre, ~100 over a whole approach) already guides the search.
    - max_grad_norm 0.5: clips rare huge gradients from -150 boundary events.
    """

    total_steps: int = 800_000
    """Environment steps per member (paper Table 2); rounded up to whole updates."""
    num_envs: int = 512
    """Parallel environments per member."""
    unroll_length: int = 4
    """Steps per environment per update."""
    num_minibatches: int = 4
    """Minibatches per epoch; each holds num_envs / num_minibatches whole unrolls."""
    num_epochs: int = 10
    learning_rate: float = 1e-3
    discounting: float = 0.98
    gae_lambda: float = 0.95
    clipping_epsilon: float = 0.2
    entropy_cost: float = 1e-3
    vf_coefficient: float = 0.5
    reward_scaling: float = 0.01
    max_grad_norm: float = 0.5
    hidden_sizes: tuple[int, ...] = (64, 64)
    """Hidden layers of the policy and of the value network (tanh, orthogonal init)."""
    init_noise_std: float = 0.3
    """Initial std of the Gaussian before the tanh squashing, the same in every
    state (the policy's mean starts near zero thrust; see ppo.make_networks).
    Exploration noise is paid for in fuel: at 0.3 a six-thruster body spends
    about 1 N s per newton of its thrust per step on noise alone, and the
    CW law of reference.py, given the same noise, still succeeds at
    0.1 but not at 0.25 (a tank lasts tens of steps). 0.3 explores widely at
    first and PPO narrows it; 0.1 learned more slowly in early FEEnv runs and
    gives the same MEEnv mean over five seeds (docs/learning.md). A residual
    policy (TaskConfig.base_law) wants little: at 0.3 its noise spends the
    fuel the law needs, and 0.03 stays closer to the law than 0.1."""
    learning_rate_end: float | None = None
    """None: the learning rate stays learning_rate throughout (as in the
    paper and brax's ppo.train). A number: it falls linearly to this value
    over the run's gradient steps, the usual PPO annealing, so the last
    updates refine the policy instead of moving it as far as the first."""
    updates_per_chunk: int = 10
    """Updates compiled into one call; progress is printed after each chunk."""

    def __post_init__(self):
        for name in ("total_steps", "num_envs", "unroll_length", "num_minibatches", "num_epochs",
                     "updates_per_chunk"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 1:
                raise ValueError(f"{name} must be a positive integer, got {getattr(self, name)!r}")
        if self.num_envs % self.num_minibatches:
            raise ValueError(f"num_envs ({self.num_envs}) must be divisible by num_minibatches "
                             f"({self.num_minibatches})")
        if not self.learning_rate > 0:
            raise ValueError(f"learning_rate must be positive, got {self.learning_rate!r}")
        if self.learning_rate_end is not None and not 0 <= self.learning_rate_end <= self.learning_rate:
            raise ValueError(f"learning_rate_end must be None or in [0, learning_rate], "
                             f"got {self.learning_rate_end!r}")
        if not (0 < self.discounting <= 1 and 0 <= self.gae_lambda <= 1):
            raise ValueError("need 0 < discounting <= 1 and 0 <= gae_lambda <= 1")
        if not self.hidden_sizes or any(not isinstance(h, int) or h < 1 for h in self.hidden_sizes):
            raise ValueError(f"hidden_sizes must be positive integers, got {self.hidden_sizes!r}")
        if not self.init_noise_std > 1e-3:
            raise ValueError(f"init_noise_std must be above 0.001 (the distribution's floor), "
                             f"got {self.init_noise_std!r}")

    @property
    def steps_per_update(self) -> int:
        return self.num_envs * self.unroll_length

    @property
    def num_updates(self) -> int:
        return -(-self.total_steps // self.steps_per_update)


@dataclasses.dataclass(frozen=True)
class FitnessConfig:
    """MA = w1 f_s - w2 f_c - w3 f_m + w4 F (paper eq. 15, with the signs written out).

    The paper calls every weight positive yet lower cost and a body closer to
    its centre of mass are better, so the minus signs are explicit here. The
    paper gives no values; ours put the three morphology terms on the scale of
    the reward: F runs from about -150 (out of bounds) to over +100 (success),
    and a body's terms then move MA by a few tens, enough to rank bodies that
    learn equally well without outweighing whether they learn at all.
    """

    w_symmetry: float = 50.0
    """w1: full mirror symmetry (f_s = 1) is worth half a success bonus."""

    w_centrality: float = 50.0
    """w2: typical f_c is 0.3-0.6, so -15 to -30."""

    w_cost: float = 1.0
    """w3: typical f_m is 10-30 with the default module costs."""

    w_reward: float = 1.0
    """w4: F, the mean return of the last 100 training episodes."""


ALGORITHMS = ("ega", "ga", "random", "nsga2")
"""Outer loops: the paper's elite GA, GA+PPO, Random+PPO (section 4.3) and NSGA-II."""
ALGORITHM_NAMES = {"ega": "EGA", "ga": "GA+PPO", "random": "Random+PPO", "nsga2": "NSGA-II"}
"""How figures name them (the paper's names)."""


@dataclasses.dataclass(frozen=True)
class EvolveConfig:
    """The outer loop (paper Table 2) and what it trains with."""

    algo: Literal["ega", "ga", "random", "nsga2"] = "ega"
    """ega (the paper's), ga (GA+PPO), random (Random+PPO) or nsga2."""
    env: Literal["feenv", "meenv"] = "meenv"
    population: int = 16
    """P in Table 2."""
    children: int = 16
    """G, tournament groups per generation in Table 2: children per generation."""
    generations: int = 50
    n_init: int = 8
    """Modules per initial random genome. Not in the paper; 8 is mid-way
    between the smallest valid bodies and the 16-slot bound."""
    group: int = 4
    """Members per tournament (paper section 3)."""
    seed: int = 0
    dedupe: bool = False
    """Reuse the scores of a design seen before (same canonical hash) instead of
    retraining it. Off in the paper preset for fidelity: the paper retrains
    duplicates, whose F then varies with the training seed."""
    genome: GenomeConfig = GenomeConfig()
    operators: OperatorConfig = OperatorConfig()
    morphology: MorphologyConfig = MorphologyConfig()
    physics: PhysicsConfig = PhysicsConfig()
    task: TaskConfig = TaskConfig()
    fitness: FitnessConfig = FitnessConfig()
    ppo: PPOConfig = PPOConfig()

    def __post_init__(self):
        if self.algo not in ALGORITHMS:
            raise ValueError(f"algo must be one of {', '.join(ALGORITHMS)}, got {self.algo!r}")
        if self.env not in ("feenv", "meenv"):
            raise ValueError(f"env must be feenv or meenv, got {self.env!r}")
        if self.population < self.group:
            raise ValueError(f"population ({self.population}) must be at least the tournament group ({self.group})")
        if self.children < 1 or self.generations < 0:
            raise ValueError("children must be >= 1 and generations >= 0")
        if not 2 <= self.n_init <= self.genome.max_modules:
            raise ValueError(f"n_init must be in 2..{self.genome.max_modules}, got {self.n_init}")


PRESETS = {
    "smoke": dict(env="feenv", population=4, children=4, generations=3, n_init=6,
                  ppo=PPOConfig(total_steps=2_048, num_envs=16, unroll_length=16, num_minibatches=2,
                                num_epochs=2, updates_per_chunk=4)),
    # Fewer bodies, each trained long enough to learn: at 41k steps no
    # body learned and the morphology terms alone ranked them.
    "quick": dict(env="feenv", population=6, children=4, generations=5, n_init=8,
                  ppo=PPOConfig(total_steps=122_880, num_envs=32, unroll_length=32, num_minibatches=4,
                                updates_per_chunk=10)),
    "paper": dict(population=16, children=16, generations=50, n_init=8, ppo=PPOConfig()),
}
"""Named scales of :func:`preset` (keyword arguments of EvolveConfig)."""


def preset(name: str, **overrides) -> EvolveConfig:
    """Named scales. smoke: a few minutes on a 2-core CPU, 3 generations.
    quick: a meaningful CPU run (~30 min). paper: Table 2 (50 x 16 x 800k; GPU)."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r} (expected one of {', '.join(PRESETS)})")
    return EvolveConfig(**{**PRESETS[name], **overrides})


def from_dict(cls, values: dict, strict: bool = True):
    """``cls`` from a JSON object (``dataclasses.asdict``'s inverse): lists
    become tuples and nested config dataclasses are built from their dicts,
    so the result is hashable like one made in Python. ``strict``: a key
    ``cls`` has no field for is a ValueError naming it (user overrides);
    otherwise it is ignored. Bad values raise the config's own ValueError."""
    if not isinstance(values, dict):
        raise ValueError(f"{cls.__name__} overrides must be a JSON object, got {values!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(fields))
    if strict and unknown:
        raise ValueError(f"{cls.__name__} has no option {unknown[0]!r} "
                         f"(options: {', '.join(fields)})")
    number = lambda x: isinstance(x, (int, float)) and not isinstance(x, bool)
    kwargs = {}
    for name, v in values.items():
        if name not in fields:
            continue
        default = fields[name].default
        if dataclasses.is_dataclass(default):
            v = from_dict(type(default), v, strict)
        elif isinstance(v, list):
            v = tuple(v)
        if number(default) and not (v is None or number(v)):
            raise ValueError(f"{cls.__name__}.{name} must be a number, got {v!r}")
        if isinstance(default, bool) and not isinstance(v, bool):
            raise ValueError(f"{cls.__name__}.{name} must be true or false, got {v!r}")
        kwargs[name] = v
    return cls(**kwargs)


def from_flag(parser, cls, values: dict):
    """:func:`from_dict` for a script's JSON flag: a bad option or value ends
    the script with ``parser``'s one-line usage error instead of a traceback."""
    try:
        return from_dict(cls, values)
    except (TypeError, ValueError) as e:
        parser.error(str(e))


def json_object(text: str) -> dict:
    """A command-line JSON object of config overrides (an argparse type)."""
    import argparse
    import json
    try:
        value = json.loads(text)
    except json.JSONDecodeError as e:
        raise argparse.ArgumentTypeError(f"not JSON ({e})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object like '{{\"num_envs\": 128}}', got {text!r}")
    return value


@dataclasses.dataclass(frozen=True)
class ClusterConfig:
    """Processes that run one evolution together (``jax.distributed``; cluster.py).
    Not part of a run's configuration: the results do not depend on it beyond
    round-off, and a run may be resumed on another cluster."""

    coordinator: str | None = None
    """host:port of process 0, which every process connects to."""
    num_processes: int = 1
    process_id: int = 0
    """0 .. num_processes - 1; process 0 writes the run directory."""

    def __post_init__(self):
        if self.num_processes < 1:
            raise ValueError(f"num_processes must be at least 1, got {self.num_processes}")
        if not 0 <= self.process_id < self.num_processes:
            raise ValueError(f"process_id must be in 0..{self.num_processes - 1}, got {self.process_id}")
        if self.num_processes > 1 and not self.coordinator:
            raise ValueError("several processes need a coordinator (host:port of process 0)")
        if self.coordinator is not None and (":" not in self.coordinator
                                             or not self.coordinator.rsplit(":", 1)[1].isdigit()):
            raise ValueError(f"coordinator must be host:port, got {self.coordinator!r}")

