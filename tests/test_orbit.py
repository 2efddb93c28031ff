"""Tests for spacemod_mjx.orbit: float32 relative propagation vs float64 truth.

Everything JAX-side is float32 (x64 is never enabled); the float64 truth is
numpy/scipy on the host. Scenario (brief): a reference orbit through a random
point with a random plane; the evader sits at the reference point, the pursuer
50 km away in a random direction with the reference's velocity plus a few m/s,
so it drifts 100-1,700 km in one orbit, a hard case for float32.
"""
import functools

import jax
import jax.numpy as jnp
import numpy as np

from spacemod_mjx import orbit as O

DT = O.DT_DEFAULT  # 10 s
CHUNK = 20  # steps per jitted call: 200 s, the burn length and the sampling interval
N_CHUNKS = 29  # 29 * 200 s = 5,800 s, about one orbital period (5,792.8 s)
T_END = DT * CHUNK * N_CHUNKS
SEEDS = (0, 1, 2, 3)
A_THRUST = 50.0 / 100.0  # m/s^2: 50 N on 100 kg, for the first 200 s

_stack = lambda trees: jax.tree_util.tree_map(lambda *x: jnp.stack(x), *trees)


def _chunk_fn(compensated):
    f = lambda ref, t0, s, a: O.propagate(ref, t0, s, a, DT, CHUNK, compensated)
    return jax.jit(jax.vmap(f, in_axes=(0, None, 0, 0)))


_PROP = {True: _chunk_fn(True), False: _chunk_fn(False)}


def _scenario(seed):
    rng = np.random.default_rng(seed)
    ref = O.reference_orbit_from_point(rng.normal(size=3), rng.normal(size=3))
    r0, v0 = O.reference_eci(ref, 0.0)
    d = rng.normal(size=3)
    pursuer = (r0 + 5e4 * d / np.linalg.norm(d), v0 + 2.0 * rng.normal(size=3))
    u = rng.normal(size=3)
    # float32-representable, so host and device apply the very same thrust.
    a = (A_THRUST * u / np.linalg.norm(u)).astype(np.float32).astype(np.float64)
    return ref, (r0, v0), pursuer, a


def _propagate(refs, states, a_burn, compensated=True):
    """Run N_CHUNKS chunks; a_burn [B, 3] during the first chunk. Returns states at 0, 200, ... s."""
    out = [states]
    for k in range(N_CHUNKS):
        a = a_burn if k == 0 else jnp.zeros_like(a_burn)
        states = _PROP[compensated](refs, jnp.float32(k * CHUNK * DT), states, a)
        out.append(states)
    return out


@functools.lru_cache(maxsize=None)
def _cases(thrust, compensated=True):
    """Float32 and float64 trajectories for evader and pursuer of every seed.

    Returns (refs, t, traj, truth): traj[k] is the batched RelState at t[k] for the
    batch [evader_0, pursuer_0, evader_1, ...]; truth[i] = (r, v) [len(t), 3].
    """
    t = np.arange(N_CHUNKS + 1) * CHUNK * DT
    refs, states, accs, truth = [], [], [], []
    for seed in SEEDS:
        ref, ev, pu, a = _scenario(seed)
        for who, (r, v) in (("evader", ev), ("pursuer", pu)):
            a_i = a if (thrust and who == "pursuer") else np.zeros(3)
            refs.append(ref)
            states.append(O.from_eci(ref, 0.0, r, v))
            accs.append(a_i.astype(np.float32))
            fn = (lambda tt, a_i=a_i: a_i if tt < CHUNK * DT else np.zeros(3)) if a_i.any() else None
            truth.append(O.two_body_reference(r, v, t, a_ext_fn=fn))
    traj = _propagate(_stack(refs), _stack(states), jnp.asarray(np.stack(accs)), compensated)
    return refs, t, traj, truth


def _final_errors(thrust, compensated=True):
    refs, t, traj, truth = _cases(thrust, compensated)
    last = traj[-1]
    errs = []
    for i, ref in enumerate(refs):
        s = jax.tree_util.tree_map(lambda x: x[i], last)
        errs.append(np.linalg.norm(O.to_eci(ref, t[-1], s)[0] - truth[i][0][-1]))
    return np.array(errs)  # [evader_0, pursuer_0, ...]


def test_phase_is_accurate_to_float32_resolution():
    ref = O.reference_orbit_from_point(np.array([1.0, 2.0, 3.0]), np.array([0.0, 1.0, -1.0]))
    t = np.arange(0.0, 2.0e4, 0.5)
    n = O._frame64(ref)[3]
    exact = np.mod(n * t + np.pi, 2 * np.pi) - np.pi
    got = np.asarray(jax.jit(jax.vmap(O.phase, (None, 0)))(ref, jnp.asarray(t, jnp.float32)), np.float64)
    err = np.abs(np.mod(got - exact + np.pi, 2 * np.pi) - np.pi)
    assert err.max() < 1.5e-7  # half an ulp at pi is 1.2e-7
    # Evidence: the naive float32 n*t is an order of magnitude worse.
    naive = np.float32(n) * t.astype(np.float32)
    naive_err = np.abs(np.mod(naive.astype(np.float64) - n * t + np.pi, 2 * np.pi) - np.pi)
    assert naive_err.max() > 1e-6


def test_direction_is_unbiased():
    # Systematic direction errors (non-orthonormal float32 basis, biased
    # normalisation) were the largest error source at large offsets.
    ref = O.reference_orbit_from_point(np.array([0.3, -1.0, 0.2]), np.array([1.0, 0.5, 2.0]))
    t = np.arange(0.0, 5800.0, 0.5)
    radius, e1, e2, n = O._frame64(ref)
    exact = np.cos(n * t)[:, None] * e1 + np.sin(n * t)[:, None] * e2
    got = np.asarray(jax.jit(jax.vmap(O.direction, (None, 0)))(ref, jnp.asarray(t, jnp.float32)), np.float64)
    err = got - exact
    assert np.sqrt(np.mean(err**2, axis=0)).max() < 3e-8
    assert np.abs(err.mean(axis=0)).max() < 3e-9
    r, v = O.reference_eci(ref, t[::100])
    np.testing.assert_allclose(np.linalg.norm(r, axis=-1), radius, rtol=1e-14)
    np.testing.assert_allclose(np.sum(r * v, -1), 0.0, atol=1e-3)


def test_differential_gravity_vs_float64():
    rng = np.random.default_rng(0)
    mags = np.logspace(0.0, np.log10(2e5), 256)  # 1 m .. 200 km
    d = rng.normal(size=(256, 3))
    e = rng.normal(size=(256, 3))
    r_ref = (O.R_REF_DEFAULT * e / np.linalg.norm(e, axis=1, keepdims=True)).astype(np.float32)
    rho = (mags[:, None] * d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    g = lambda r: -O.MU_EARTH * r / np.linalg.norm(r, axis=1, keepdims=True) ** 3
    r64, p64 = r_ref.astype(np.float64), rho.astype(np.float64)
    truth = g(r64 + p64) - g(r64)
    rel = lambda a: np.linalg.norm(np.asarray(a, np.float64) - truth, axis=1) / np.linalg.norm(truth, axis=1)

    battin = rel(jax.jit(jax.vmap(O.differential_gravity))(r_ref, rho))

    def naive(r, x):
        return O.MU_EARTH * (r / jnp.linalg.norm(r) ** 3 - (r + x) / jnp.linalg.norm(r + x) ** 3)

    direct = rel(jax.jit(jax.vmap(naive))(r_ref, rho))
    assert battin.max() < 2e-6  # measured 5e-7
    # Evidence: the direct float32 formula is badly wrong at small offsets.
    assert np.median(direct[mags < 10.0]) > 1e-2
    assert np.median(direct[mags < 1e3]) > 100 * battin.max()


def test_relative_acceleration_on_the_reference_orbit():
    ref = O.reference_orbit_from_point(np.array([-1.0, 0.4, 0.1]), np.array([0.2, 0.1, 1.0]))
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 5800.0, 290.0)
    rho = (rng.normal(size=(t.size, 3)) * 5e4).astype(np.float32)
    r_p, _ = O.reference_eci(ref, t)
    g = lambda r: -O.MU_EARTH * r / np.linalg.norm(r, axis=1, keepdims=True) ** 3
    truth = g(r_p + rho.astype(np.float64)) - g(r_p)
    f = jax.jit(jax.vmap(O.relative_acceleration, (None, 0, 0, None)))
    got = np.asarray(f(ref, jnp.asarray(t, jnp.float32), rho, jnp.zeros(3)), np.float64)
    assert (np.linalg.norm(got - truth, axis=1) / np.linalg.norm(truth, axis=1)).max() < 1e-6


def test_eci_round_trip_is_exact():
    ref, _, (r, v), _ = _scenario(5)
    s = O.from_eci(ref, 1234.0, r, v)
    assert s.rho.dtype == jnp.float32
    r2, v2 = O.to_eci(ref, 1234.0, s)
    assert np.abs(r2 - r).max() < 1e-6 and np.abs(v2 - v).max() < 1e-9


def test_one_orbit_coast_vs_solve_ivp():
    err = _final_errors(thrust=False)
    print("coast final position errors [m] (evader, pursuer per seed):", np.round(err, 4))
    assert err[0::2].max() < 1e-3  # evader at the reference point stays on it
    assert err[1::2].max() < 0.2  # measured <= 0.05 m at dt = 10 s; acceptance 1 m


def test_one_orbit_with_burn_vs_solve_ivp():
    err = _final_errors(thrust=True)
    print("burn+coast final position errors [m]:", np.round(err, 4))
    assert err[1::2].max() < 0.2  # measured <= 0.05 m here (0.07 m worst of 8 seeds)


def test_compensated_accumulation_helps():
    comp = _final_errors(thrust=False)[1::2]
    plain = _final_errors(thrust=False, compensated=False)[1::2]
    print("pursuer errors [m] compensated:", np.round(comp, 4), "plain float32:", np.round(plain, 4))
    assert np.mean(plain) > 5 * np.mean(comp)  # measured ~30x


def _energy_h(r, v):
    return 0.5 * np.sum(v * v, -1) - O.MU_EARTH / np.linalg.norm(r, axis=-1), np.cross(r, v)


def test_energy_and_angular_momentum_conserved():
    refs, t, traj, _ = _cases(thrust=False)
    worst_e = worst_h = 0.0
    for i in range(1, len(refs), 2):  # pursuers
        rv = [O.to_eci(refs[i], tk, jax.tree_util.tree_map(lambda x: x[i], s)) for tk, s in zip(t, traj)]
        e, h = _energy_h(np.array([x[0] for x in rv]), np.array([x[1] for x in rv]))
        worst_e = max(worst_e, np.abs(e / e[0] - 1).max())
        worst_h = max(worst_h, (np.linalg.norm(h - h[0], axis=1) / np.linalg.norm(h[0])).max())
    print(f"max relative drift over one orbit: energy {worst_e:.2e}, |h| {worst_h:.2e}")
    # Measured 9e-10 and 5e-10 on the CPU; 1.1e-8 and 5.7e-9 on an H200, whose
    # float32 transcendentals and fused multiply-adds round differently (the
    # same run is still within 0.2 m of float64 there). Plain float32 gives 1e-7.
    bound = 3e-9 if jax.default_backend() == "cpu" else 3e-8
    assert worst_e < bound and worst_h < bound

    # Negative control: RK4 with the field frozen over the step (what MJX's
    # RK4 does with xfrc_applied) must fail the same bound.
    ref, _, (r, v), _ = _scenario(SEEDS[1])

    def frozen(s, i):
        a = O.relative_acceleration(ref, i.astype(jnp.float32) * DT, s.rho, jnp.zeros(3))
        return O.rel_state(s.rho + DT * s.v + 0.5 * DT * DT * a, s.v + DT * a), None

    s = jax.jit(lambda s: jax.lax.scan(frozen, s, jnp.arange(CHUNK * N_CHUNKS))[0])(O.from_eci(ref, 0.0, r, v))
    e, _ = _energy_h(*O.to_eci(ref, T_END, s))
    e0, _ = _energy_h(r, v)
    assert abs(e / e0 - 1) > 1e3 * bound  # measured 1.4e-3


def test_jit_vmap_batch_of_8():
    keys = jax.random.split(jax.random.PRNGKey(0), 8)
    refs = jax.jit(jax.vmap(O.random_reference_orbit))(keys)
    assert refs.e1.shape == (8, 3) and refs.radius.shape == (8,)
    rho = jax.random.normal(jax.random.PRNGKey(1), (8, 3)) * 1e4
    v = jax.random.normal(jax.random.PRNGKey(2), (8, 3))
    states = jax.vmap(O.rel_state)(rho, v)
    a = jnp.zeros((8, 3)).at[:, 0].set(0.1)
    out = _PROP[True](refs, jnp.float32(0.0), states, a)
    assert out.rho.shape == (8, 3) and out.rho.dtype == jnp.float32
    assert bool(jnp.all(jnp.isfinite(out.rho)))
    for i in (0, 7):
        one = jax.tree_util.tree_map(lambda x: x[i], (refs, states))
        single = jax.jit(lambda r, s: O.propagate(r, 0.0, s, a[i], DT, CHUNK))(*one)
        np.testing.assert_allclose(np.asarray(out.rho[i]), np.asarray(single.rho), atol=1e-2)
        # The traced constructor gives the same orbit as the host-side one.
        host = O.reference_orbit_from_point(np.asarray(refs.e1[i]), np.asarray(refs.e2[i]))
        np.testing.assert_allclose(O._frame64(host)[1], O._frame64(one[0])[1], atol=1e-7)


def test_coast_closest_point_vs_float64_and_cw():
    # Pursuer 50 km out on a CW intercept course for t = 4,200 s, evader at the
    # reference point: the float32 RK4 prediction must match float64 two-body
    # truth to metres, while the linear CW prediction errs by kilometres here.
    from scipy.integrate import solve_ivp

    from spacemod_mjx import cw
    horizon, samples = 6_000.0, 61
    cases = []
    for seed in range(6):
        rng = np.random.default_rng(100 + seed)
        ref = O.reference_orbit_from_point(rng.normal(size=3), rng.normal(size=3))
        frame = np.asarray(O.lvlh(ref, 0.0), np.float64)
        n = float(ref.mean_motion)
        x = 5e4 * rng.normal(size=3)
        x *= 5e4 / np.linalg.norm(x)
        xdot = np.asarray(cw.required_velocity(jnp.asarray(x, jnp.float32), n, 4_200.0), np.float64)
        rho = frame.T @ x
        v = frame.T @ xdot + np.cross(n * frame[2], rho)   # turning-frame -> inertial relative
        cases.append((ref, O.rel_state(rho, v), O.rel_state(np.zeros(3), np.zeros(3)), x, xdot))
    fn = jax.jit(jax.vmap(lambda r, a, b: O.coast_closest_point(r, 0.0, a, b, horizon, samples)))
    d, t, p = fn(_stack([c[0] for c in cases]), _stack([c[1] for c in cases]), _stack([c[2] for c in cases]))
    cw_err = []
    for i, (ref, a, b, x, xdot) in enumerate(cases):
        ts = np.arange(0.0, horizon + 0.25, 0.5)
        truth = []
        for s in (a, b):
            r0, v0 = O.to_eci(ref, 0.0, s)
            rhs = lambda _, y: np.concatenate([y[3:], -O.MU_EARTH * y[:3] / np.dot(y[:3], y[:3]) ** 1.5])
            sol = solve_ivp(rhs, (0.0, horizon), np.concatenate([r0, v0]), method="DOP853",
                            rtol=1e-12, atol=1e-6, t_eval=ts)
            truth.append(sol.y[:3].T)
        sep = np.linalg.norm(truth[0] - truth[1], axis=1)
        k = int(np.argmin(sep))
        assert abs(float(d[i]) - sep[k]) < 20.0, (i, float(d[i]), sep[k])
        # The time of a closest approach is ill-conditioned; the position at
        # the predicted time is not.
        rel = truth[0] - truth[1]
        at = np.array([np.interp(float(t[i]), ts, rel[:, c]) for c in range(3)])
        assert np.linalg.norm(np.asarray(p[i], np.float64) - at) < 20.0, (i, np.asarray(p[i]), at)
        cw_d = float(cw.closest_point(jnp.asarray(x, jnp.float32), jnp.asarray(xdot, jnp.float32),
                                      float(ref.mean_motion), horizon, 2_401)[0])
        cw_err.append(abs(cw_d - sep[k]))
    assert min(cw_err) > 1_000.0, cw_err
