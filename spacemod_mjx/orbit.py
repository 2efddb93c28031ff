"""Translational orbital dynamics in float32, relative to a circular reference orbit.

A point's state is kept relative to a reference point P(t) on a circular Kepler
orbit of radius R: rho = r - r_P and v = dr/dt - dr_P/dt, both on ECI axes (a
non-rotating frame translating with P). Then

    d2rho/dt2 = g(r_P + rho) - g(r_P) + a_ext,    g(r) = -mu r / |r|^3.

At 7,000 km a float32 ulp is 0.5 m; offsets of tens of km have ~4 mm. See
DESIGN.md, "Physics / Frames and float32". Beyond that, float32 has traps that
each cost 0.1-1 m per orbit at large offsets (all measured; see comments):
constants rounded once are *systematic* errors (1/6, 1/R, mu/R^3, and XLA turns
x / c into x * float32(1/c)); float32 basis vectors are not orthonormal;
n*t loses precision with t; XLA's GPU sqrt is biased; increments rounded to
float32 random-walk. The state is therefore a (hi, lo) pair, advanced in
double-float arithmetic built from error-free transformations that stay exact
under FMA contraction.

Measured (one orbit from 50 km, drifting to 100-1,700 km, vs float64 DOP853,
8 seeds, coast and 200 s burn): dt = 10 s gives 0.9-1.3 cm median, 7 cm
worst; plain float32 accumulation gives 1-4 m. float64 truncation alone is
~2 mm / 3 cm / 1 m at dt = 10 / 20 / 50 s; the rest is float32 noise that
grows with |rho| (mm at the tens of km the pursuit works at).

JAX functions are pure, unbatched and vmappable; they run in float32 and never
need jax_enable_x64. Functions named in the "host" section use numpy float64
and exist for setting up states and for checking against a float64 reference.
"""
from __future__ import annotations

import flax.struct
import jax
import jax.numpy as jnp
import numpy as np

from spacemod_mjx import loops, vec

MU_EARTH = 3.986004418e14  # m^3/s^2 (EGM2008 / WGS-84 GM)
G0 = 9.80665  # m/s^2, standard gravity (for I_sp * g0)
R_REF_DEFAULT = 6_971_393.0  # m; exactly representable in float32
DT_DEFAULT = 10.0  # s; largest of 1/10/20/50 s with median error per orbit < 5 cm

# 2*pi split for Cody-Waite reduction: _TWO_PI_HI has 16 significant bits, so
# k * _TWO_PI_HI is exact in float32 for |k| < 2**8, i.e. t < ~1.5e6 s.
_TWO_PI_HI = float(np.round(2.0 * np.pi * 2.0**13) / 2.0**13)
_TWO_PI_LO = float(np.float32(2.0 * np.pi - _TWO_PI_HI))


def _pair(x: float):
    """float64 constant -> (hi, lo) float32 pair with hi + lo = x to ~1e-15."""
    hi = np.float32(x)
    return float(hi), float(np.float32(x - float(hi)))


def _mul_pair(x, hi, lo):
    # x * (hi + lo). Multiplying by one rounded constant is a *systematic*
    # relative error (up to 3e-8) in every use; XLA also rewrites x / c into
    # x * float32(1/c), so even a plain "/ 6.0" or "/ R" is such a product.
    return x * hi + x * lo


_SIXTH = _pair(1.0 / 6.0)


def _two_sum(a, b):
    # Knuth's TwoSum: s + err == a + b exactly. Additions only, so neither FMA
    # contraction nor operand order (|a| < |b| at rho = 0) can break it.
    s = a + b
    bp = s - a
    ap = s - bp
    return s, (a - ap) + (b - bp)


def _split12(x):
    # x = hi + lo exactly, each with <= 12 significant bits, so that products
    # of halves are exact. Done by masking bits, not Veltkamp's (2^12+1)*x
    # trick, which FMA contraction (XLA on GPU) would break.
    i = jax.lax.bitcast_convert_type(x, jnp.int32) & jnp.int32(-4096)
    hi = jax.lax.bitcast_convert_type(i, jnp.float32)
    return hi, x - hi


def _two_prod(a, b):
    # p + e == a * b exactly: all four half products are exact, so FMA
    # contraction cannot change them.
    p = a * b
    ah, al = _split12(a)
    bh, bl = _split12(b)
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


def _dot_minus(x, y, c: float):
    """x.y - c for [3] float32 vectors, to ~1e-12 absolute when |x.y - c| << 1."""
    xh, xl = _split12(x)
    yh, yl = _split12(y)
    hh = xh * yh  # exact
    s, r1 = _two_sum(hh[0], hh[1])
    s, r2 = _two_sum(s, hh[2])
    return (s - c) + (r1 + r2 + vec.total(xh * yl + xl * yh + xl * yl))


def _sqrt(x):
    # sqrt with one exact-residual Newton correction. On GPU XLA's float32
    # sqrt is biased (-1.2e-8 relative measured on H100), a systematic error
    # in the Encke term; this is correctly rounded to within ~1e-8 everywhere.
    s = jnp.sqrt(x)
    p, pe = _two_prod(s, s)
    return s + ((x - p) - pe) / (s + s)


def _div(a, b):
    # a / b with one exact-residual correction, for the same reason as _sqrt.
    q = a / b
    p, pe = _two_prod(q, b)
    return q + ((a - p) - pe) / b


@flax.struct.dataclass
class ReferenceOrbit:
    """Circular reference orbit r_P(t) = R (cos(n t) e1 + sin(n t) e2), ECI.

    radius: [] m. e1, e2: [3] unit vectors (to float32 rounding); e1 = r_P(0)/R,
    e2 = direction of motion at t = 0. e1_lo, e2_lo: [3] corrections (~1e-7)
    such that e1 + e1_lo, e2 + e2_lo are orthonormal to ~1e-14 (first-order
    Lowdin; float32 vectors themselves cannot be). mean_motion: [] rad/s
    (float32 copy, for information). n_hi + n_lo: [] the float64 mean motion split so that
    t * n_hi is exact in float32 (n_hi has 8 significant bits). n2_hi + n2_lo:
    [] mu / R^3 = n^2 as a float32 pair (float32 alone is off by 1.5e-8, a
    systematic error in every relative acceleration). inv_r_hi + inv_r_lo: []
    1/R as a pair, for the same reason.
    """

    radius: jax.Array
    e1: jax.Array
    e2: jax.Array
    e1_lo: jax.Array
    e2_lo: jax.Array
    mean_motion: jax.Array
    n_hi: jax.Array
    n_lo: jax.Array
    n2_hi: jax.Array
    n2_lo: jax.Array
    inv_r_hi: jax.Array
    inv_r_lo: jax.Array


@flax.struct.dataclass
class RelState:
    """Relative state of one point. rho, v: [3] m, m/s (ECI axes, relative to P).

    rho_c, v_c: [3] low halves: the state is rho + rho_c, v + v_c, with
    |rho_c| <= ulp(rho) / 2. Use rho alone where float32 is enough.
    """

    rho: jax.Array
    v: jax.Array
    rho_c: jax.Array
    v_c: jax.Array


def rel_state(rho, v) -> RelState:
    """RelState with zero compensation. rho, v: [3]."""
    rho = jnp.asarray(rho, jnp.float32)
    v = jnp.asarray(v, jnp.float32)
    return RelState(rho, v, jnp.zeros_like(rho), jnp.zeros_like(v))


def _mean_motion64(radius: float) -> float:
    r = float(np.float32(radius))  # the float32 value is the definition of R
    return float(np.sqrt(MU_EARTH / r**3))


def reference_orbit_from_point(r0_hat, v_dir, radius: float = R_REF_DEFAULT) -> ReferenceOrbit:
    """Circular orbit through radius * r0_hat at t = 0, moving towards v_dir.

    r0_hat, v_dir: [3] (jnp or numpy; traceable, so this can be vmapped over
    directions). Only the part of v_dir normal to r0_hat is used. radius must be
    a Python float: the mean-motion split is computed on the host in float64.
    """
    n64 = _mean_motion64(radius)
    m, e = np.frexp(n64)
    n_hi = float(np.ldexp(np.round(m * 2.0**8), e - 8))
    e1 = jnp.asarray(r0_hat, jnp.float32)
    e1 = e1 / jnp.sqrt(vec.dot(e1, e1))
    e2 = jnp.asarray(v_dir, jnp.float32)
    e2 = e2 - vec.dot(e2, e1) * e1
    e2 = e2 / jnp.sqrt(vec.dot(e2, e2))
    # Gram matrix of (e1, e2) minus I, exactly enough (~1e-12) to correct it.
    # Without this, |e1| != |e2| and e1.e2 != 0 (~1e-7 each) make a phase
    # ripple at 2n of that size: a bias lasting ~1000 s that cost 0.5 m per
    # orbit at 1,700 km offset.
    a = _dot_minus(e1, e1, 1.0)
    b = _dot_minus(e2, e2, 1.0)
    d = _dot_minus(e1, e2, 0.0)
    e1_lo = -0.5 * (a * e1 + d * e2)
    e2_lo = -0.5 * (d * e1 + b * e2)
    f32 = lambda x: jnp.asarray(np.float32(x))
    r64 = float(np.float32(radius))
    return ReferenceOrbit(f32(r64), e1, e2, e1_lo, e2_lo, f32(n64), f32(n_hi), f32(n64 - n_hi),
                          *map(f32, _pair(n64 * n64)), *map(f32, _pair(1.0 / r64)))


def random_reference_orbit(key, radius: float = R_REF_DEFAULT) -> ReferenceOrbit:
    """Reference point uniform on the sphere, orbit plane uniform (random normal direction)."""
    k1, k2 = jax.random.split(key)
    return reference_orbit_from_point(
        jax.random.normal(k1, (3,)), jax.random.normal(k2, (3,)), radius
    )


def _phase_pair(ref: ReferenceOrbit, t):
    # (theta, theta_lo): n t mod 2 pi as a float32 pair. t * n_hi is exact when
    # t has <= 16 significant bits (any multiple of dt/2 for dt = 1, 10, 20,
    # 50 s up to ~3e4 s); the 2 pi reduction is exact (Cody-Waite); the rest
    # is small, so theta + theta_lo is good to ~1e-11 rad.
    t = jnp.asarray(t, jnp.float32)
    a = t * ref.n_hi
    k = jnp.round(a * (1.0 / (2.0 * np.pi)))
    return _two_sum(a - k * _TWO_PI_HI, t * ref.n_lo - k * _TWO_PI_LO)


def phase(ref: ReferenceOrbit, t) -> jax.Array:
    """Orbit angle n t reduced to [-pi, pi], float32. t: [] s.

    Naive float32 n*t at t = 2e4 s (22 rad) has an ulp of 1.9e-6 rad (7 m of
    r_P), and float32(n) alone drifts 3e-8 rad per radian (measured: 6.7e-8
    rad mean error over one orbit). This is within half an ulp of [-pi, pi].
    """
    return _phase_pair(ref, t)[0]


def direction(ref: ReferenceOrbit, t) -> jax.Array:
    """r_P(t) / R: [3], float32, unbiased and ~1.5e-8 rms per component.

    Near float32's own rounding of the exact value (1.2e-8 rms): the phase
    remainder and the rounding of c*e1 + s*e2 are carried as a low part and
    added once. A plain float32 evaluation is ~3x noisier, which matters
    because the gravity-gradient error it makes grows with |rho|.
    """
    th, th_lo = _phase_pair(ref, t)
    c, s = jnp.cos(th), jnp.sin(th)
    p1, q1 = _two_prod(c, ref.e1)
    p2, q2 = _two_prod(s, ref.e2)
    hi, q3 = _two_sum(p1, p2)
    lo = (q1 + q2 + q3) + (c * ref.e1_lo + s * ref.e2_lo) + th_lo * (c * ref.e2 - s * ref.e1)
    return hi + lo


def position(ref: ReferenceOrbit, t) -> jax.Array:
    """r_P(t): [3] m, ECI, float32 (0.5 m resolution; use it for output, not for gravity)."""
    return ref.radius * direction(ref, t)


def lvlh(ref: ReferenceOrbit, t) -> jax.Array:
    """The reference point's local frame at t: [3, 3], rows radial, along-track
    and orbit normal (ECI unit vectors). It turns at the mean motion about the
    normal, so the Clohessy-Wiltshire relative motion is the same in it for
    every orbit plane."""
    radial = direction(ref, t)
    normal = jnp.cross(ref.e1, ref.e2)
    return jnp.stack([radial, jnp.cross(normal, radial), normal])


def velocity(ref: ReferenceOrbit, t) -> jax.Array:
    """dr_P/dt (t): [3] m/s, ECI, float32."""
    th = phase(ref, t)
    return (ref.radius * ref.mean_motion) * (-jnp.sin(th) * ref.e1 + jnp.cos(th) * ref.e2)


def _encke_bracket(e_hat, radius, inv_r, rho):
    # Battin's Encke form. With r = R e + rho:
    #   q = |r|^2/R^2 - 1 = (2 e.rho + rho.rho/R)/R          (small terms only)
    #   u = (1+q)^(3/2) = |r|^3/R^3,  F = u - 1 = q(3 + 3q + q^2)/(1 + u)
    #   R^3 [g(R e) - g(r)]/mu = r R^3/|r|^3 - R e = -(rho - (F/u) r)
    # so no ~8 m/s^2 terms are ever subtracted. inv_r: (hi, lo) of 1/R.
    # Returns rho - (F/u) r.
    q = _mul_pair(2.0 * vec.dot(e_hat, rho) + _mul_pair(vec.dot(rho, rho), *inv_r), *inv_r)
    u = (1.0 + q) * _sqrt(1.0 + q)
    f = _div(q * (3.0 + q * (3.0 + q)), 1.0 + u)
    return rho - _div(f, 1.0 + f) * (radius * e_hat + rho)


def differential_gravity(r_ref, rho, mu: float = MU_EARTH) -> jax.Array:
    """g(r_ref + rho) - g(r_ref) = mu [r_ref/|r_ref|^3 - r/|r|^3], r = r_ref + rho.

    r_ref, rho: [3] m -> [3] m/s^2, float32. Both terms are ~8 m/s^2 while their
    difference is ~n^2 |rho| (~1e-6 m/s^2 at 1 m), so the direct float32 form
    cancels catastrophically; this one (Battin's f(q), see _encke_bracket) keeps
    ~1e-7 relative accuracy for any |rho|.
    """
    radius = jnp.sqrt(vec.dot(r_ref, r_ref))
    inv_r = 1.0 / radius
    return -(mu * inv_r**3) * _encke_bracket(r_ref * inv_r, radius, (inv_r, 0.0), rho)


def relative_acceleration(ref: ReferenceOrbit, t, rho, a_ext) -> jax.Array:
    """d2rho/dt2 = differential gravity at time t + a_ext. rho, a_ext: [3] -> [3].

    Same as differential_gravity(position(ref, t), rho) + a_ext, but uses the
    exact R and the float32-pair n^2 of the reference instead of rounded |r_P|
    and mu/|r_P|^3, whose errors would be systematic over an orbit.
    """
    b = _encke_bracket(direction(ref, t), ref.radius, (ref.inv_r_hi, ref.inv_r_lo), rho)
    return a_ext - _mul_pair(b, ref.n2_hi, ref.n2_lo)


def _dd_mul(a, a_lo, b, b_lo):
    # (a + a_lo) * (b + b_lo) as an unnormalised pair, ~2^-44 relative.
    p, e = _two_prod(a, b)
    return p, e + (a * b_lo + a_lo * b)


def _dd_sum3(a, b, c):
    # a + b + c as a pair (s, err).
    s, e1 = _two_sum(a, b)
    s, e2 = _two_sum(s, c)
    return s, e1 + e2


def step(ref: ReferenceOrbit, t, state: RelState, a_ext, dt, compensated: bool = True) -> RelState:
    """One RK4 step of the relative motion from time t to t + dt.

    t, dt: [] s. a_ext: [3] m/s^2 on ECI axes, held constant over the step (e.g.
    thrust / mass). The differential gravity is re-evaluated at each stage's
    own time and position (MJX's RK4 holds it fixed: 227 km error per orbit,
    DESIGN.md). compensated (static): True forms the increments and adds them
    to the (hi, lo) state in double-float arithmetic; False is plain float32,
    kept for measuring what that buys.
    """
    h = jnp.asarray(dt, jnp.float32)
    t = jnp.asarray(t, jnp.float32)
    rho, rc, v, vc = state.rho, state.rho_c, state.v, state.v_c
    v0 = v + vc
    acc = lambda tt, x: relative_acceleration(ref, tt, x, a_ext)
    # Nystrom form of classical RK4: the same stages as RK4 on (rho, v).
    # Stage inputs are plain float32: their rounding is random and small.
    k1 = acc(t, rho + rc)
    k2 = acc(t + 0.5 * h, rho + (rc + 0.5 * h * v0))
    k3 = acc(t + 0.5 * h, rho + (rc + (0.5 * h * v0 + 0.25 * h * h * k1)))
    k4 = acc(t + h, rho + (rc + (h * v0 + 0.5 * h * h * k2)))
    if not compensated:
        d_rho = h * v0 + _mul_pair((k1 + k2 + k3) * (h * h), *_SIXTH)
        d_v = _mul_pair((k1 + k4 + 2.0 * (k2 + k3)) * h, *_SIXTH)
        zero = jnp.zeros_like(rho)
        return RelState(rho + d_rho, v + d_v, zero, zero)
    # Rounding each increment to float32 would cost ulp(d_v)/2 per step, a
    # random walk of 0.1-0.4 m per orbit at 1,000+ km offsets (dt = 10 s).
    # So: d_v = (h/6)(k1 + 2 k2 + 2 k3 + k4), d_rho = h v + (h^2/6)(k1 + k2 + k3)
    # as (hi, lo) pairs, then added to the state with TwoSum.
    h6 = _dd_mul(h, 0.0, *_SIXTH)
    hh6 = _dd_mul(h, 0.0, *h6)
    s_k, s_e = _dd_sum3(k1, k4, 2.0 * k2)
    s_k, e = _two_sum(s_k, 2.0 * k3)
    dv, dv_e = _dd_mul(s_k, s_e + e, *h6)
    t_k, t_e = _dd_sum3(k1, k2, k3)
    dr2, dr2_e = _dd_mul(t_k, t_e, *hh6)
    dr1, dr1_e = _dd_mul(h, 0.0, v, vc)
    v_n, e = _two_sum(v, dv)
    v_n, v_c = _two_sum(v_n, vc + (dv_e + e))
    r_n, e1 = _two_sum(rho, dr1)
    r_n, e2 = _two_sum(r_n, dr2)
    r_n, r_c = _two_sum(r_n, rc + ((dr1_e + dr2_e) + (e1 + e2)))
    return RelState(r_n, v_n, r_c, v_c)


def propagate(ref: ReferenceOrbit, t0, state: RelState, a_ext, dt, n: int,
              compensated: bool = True) -> RelState:
    """n steps of `step` from t0 with constant a_ext, in one lax.scan. n: static int.

    Step i starts at t0 + i*dt, computed afresh (exact for "round" t0, dt)
    rather than accumulated.
    """
    t0 = jnp.asarray(t0, jnp.float32)
    dt = jnp.asarray(dt, jnp.float32)

    def body(s, i):
        return step(ref, t0 + i.astype(jnp.float32) * dt, s, a_ext, dt, compensated), None

    state, _ = jax.lax.scan(body, state, jnp.arange(n, dtype=jnp.int32))
    return state


def coast_track(ref: ReferenceOrbit, t, a: RelState, b: RelState, horizon: float, samples: int):
    """Where a is relative to b over the next ``horizon`` s if neither thrusts.

    Both are integrated under the full differential gravity (RK4, ``samples``
    static, evenly spaced over the horizon, one RK4 step apart, the first at
    t). t: [] s; a, b: RelState. Returns (positions [samples, 3] m, velocities
    [samples, 3] m/s) of a - b, ECI axes.
    """
    t = jnp.asarray(t, jnp.float32)
    dt = horizon / (samples - 1)
    plain = lambda s: RelState(s.rho + s.rho_c, s.v + s.v_c, jnp.zeros_like(s.rho), jnp.zeros_like(s.v))
    both = jax.tree_util.tree_map(lambda x, y: jnp.stack([x, y]), plain(a), plain(b))
    advance = jax.vmap(lambda s, tt: step(ref, tt, s, jnp.zeros(3), dt, compensated=False), in_axes=(0, None))

    def one(s, i):
        return advance(s, t + i.astype(jnp.float32) * dt), (s.rho[0] - s.rho[1], s.v[0] - s.v[1])

    last, (d, u) = loops.scan(one, both, jnp.arange(samples - 1), unroll=10)
    return (jnp.concatenate([d, (last.rho[0] - last.rho[1])[None]]),
            jnp.concatenate([u, (last.v[0] - last.v[1])[None]]))


def closest_on_track(d, u, dt: float):
    """The closest approach of a sampled track (:func:`coast_track`, samples
    ``dt`` s apart). Near the closest sample the relative motion is taken as a
    straight line, which places the minimum between samples. Returns
    (distance [] m, time from the first sample [] s, position [3] there)."""
    samples = d.shape[0]
    i = jnp.argmin(jnp.sum(d * d, axis=-1))
    di, ui = d[i], u[i]
    lo = jnp.where(i > 0, -dt, 0.0)
    hi = jnp.where(i < samples - 1, dt, 0.0)
    tau = jnp.clip(-vec.dot(di, ui) / jnp.maximum(vec.dot(ui, ui), 1e-12), lo, hi)
    p = di + ui * tau
    return jnp.sqrt(vec.dot(p, p)), i.astype(jnp.float32) * dt + tau, p


def coast_closest_point(ref: ReferenceOrbit, t, a: RelState, b: RelState, horizon: float, samples: int):
    """Where a passes closest to b within ``horizon`` s if neither thrusts
    (:func:`coast_track`, then :func:`closest_on_track`). The
    Clohessy-Wiltshire closed form (``cw.closest_point``) is linear in the
    separation and, for the intercept courses of a 50 km pursuit, errs by
    kilometres (tests/test_orbit.py), as much as the capture shell is wide.

    t: [] s; a, b: RelState. Returns (distance [] m, time from t [] s,
    relative position a - b [3] m there, ECI axes).
    """
    return closest_on_track(*coast_track(ref, t, a, b, horizon, samples), horizon / (samples - 1))

# ----------------------------------------------------------------------------
# Host helpers (numpy float64). The float64 reference orbit is *defined* from
# the float32 fields: R = float64(radius), n = sqrt(mu / R^3), and the basis
# e + e_lo, orthonormalised, so it is an exact circular Kepler orbit.
# ----------------------------------------------------------------------------


def _frame64(ref: ReferenceOrbit):
    radius = np.asarray(ref.radius, np.float64)
    f64 = lambda x: np.asarray(x, np.float64)
    m = np.stack([f64(ref.e1) + f64(ref.e1_lo), f64(ref.e2) + f64(ref.e2_lo)], -1)
    # Symmetric (Lowdin) orthonormalisation: changes m by ~1e-14 only, but makes
    # the float64 orbit an exact circle.
    w, v = np.linalg.eigh(np.swapaxes(m, -1, -2) @ m)
    m = m @ (v * w[..., None, :] ** -0.5) @ np.swapaxes(v, -1, -2)
    return radius, m[..., 0], m[..., 1], np.sqrt(MU_EARTH / radius**3)


def reference_eci(ref: ReferenceOrbit, t):
    """(r_P, v_P) at time t (float64 s), float64 [..., 3]."""
    radius, e1, e2, n = _frame64(ref)
    th = (n * np.asarray(t, np.float64))[..., None]
    r = radius[..., None] * (np.cos(th) * e1 + np.sin(th) * e2)
    v = (radius * n)[..., None] * (-np.sin(th) * e1 + np.cos(th) * e2)
    return r, v


def to_eci(ref: ReferenceOrbit, t, state: RelState):
    """Inertial (r, v), float64 [..., 3], including the compensation terms."""
    r_p, v_p = reference_eci(ref, t)
    f64 = lambda x: np.asarray(x, np.float64)
    return (r_p + f64(state.rho) + f64(state.rho_c), v_p + f64(state.v) + f64(state.v_c))


def from_eci(ref: ReferenceOrbit, t, r, v) -> RelState:
    """RelState for inertial float64 (r, v) [..., 3]: hi = float32 rounding, lo = the rest."""
    r_p, v_p = reference_eci(ref, t)

    def split(x):
        hi = x.astype(np.float32)
        return jnp.asarray(hi), jnp.asarray((x - hi).astype(np.float32))

    (rho, rho_c), (vel, v_c) = split(np.asarray(r, np.float64) - r_p), split(np.asarray(v, np.float64) - v_p)
    return RelState(rho, vel, rho_c, v_c)


def two_body_reference(r0, v0, t_eval, a_ext_fn=None, rtol: float = 1e-12, atol: float = 1e-6):
    """Float64 ECI two-body propagation (scipy DOP853), for tests.

    r0, v0: [3] at t_eval[0]; t_eval: [T] increasing. a_ext_fn(t) -> [3] m/s^2
    (optional). Each interval between consecutive t_eval points is its own
    solve_ivp call and a_ext_fn is sampled only strictly inside it, so a_ext may
    jump at t_eval points (burn on/off) without costing accuracy.
    Returns r, v: [T, 3] float64.
    """
    from scipy.integrate import solve_ivp

    t_eval = np.asarray(t_eval, np.float64)
    y = np.concatenate([np.asarray(r0, np.float64), np.asarray(v0, np.float64)])
    out = [y]
    for ta, tb in zip(t_eval[:-1], t_eval[1:]):
        eps = 1e-9 * (tb - ta)

        def rhs(t, s, ta=ta, tb=tb, eps=eps):
            r = s[:3]
            a = -MU_EARTH * r / np.dot(r, r) ** 1.5
            if a_ext_fn is not None:
                a = a + np.asarray(a_ext_fn(min(max(t, ta + eps), tb - eps)), np.float64)
            return np.concatenate([s[3:], a])

        sol = solve_ivp(rhs, (ta, tb), y, method="DOP853", rtol=rtol, atol=atol)
        y = sol.y[:, -1]
        out.append(y)
    out = np.stack(out)
    return out[:, :3], out[:, 3:]
