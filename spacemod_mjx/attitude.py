"""Rigid-body rotation: quaternions, a torque-limited attitude law, and a
rotation integrator that stays stable when a body tumbles.

Why not MJX's own integrator for rotation: MuJoCo's Euler step treats the
gyroscopic term w x Iw explicitly. A body that an off-centre thruster spins up
to 15 rad/s (50 N at 0.3 m on ~10 kg m^2, for 10 s) then diverges within a few
dozen steps even at dt = 0.1 s, and MJX has no fully implicit integrator. The
splitting below composes exact rotations, as in Dullweber, Leimkuhler &
McLachlan (J. Chem. Phys. 107, 1997), so it conserves the world angular
momentum of a torque-free body to round-off and its energy error stays bounded
at any step size. It splits the kinetic energy as a sphere plus what the body
has beyond it about two principal axes (of the kind Fasso compares,
"Comparison of splitting algorithms for the rigid body", J. Comput. Phys. 189,
2003) rather than into the three principal axes: the sphere's part is exact and
commutes with the rest, so the splitting error scales with the body's
departure from a sphere. For the module bodies that is
20-50x less error than the three-axis splitting at the same step.

Quaternions are MuJoCo's: (w, x, y, z), rotating body coordinates into world
coordinates. Angular velocity and torque are in body coordinates, as in
MuJoCo's free joint.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from spacemod_mjx import loops
from spacemod_mjx.vec import mv, norm


def quat_mul(a, b):
    """Hamilton product a * b: [4] x [4] -> [4].

    Written out per component: batched, ``jnp.dot`` is a dot_general, which
    a GPU compiler may run as a library call (and at TF32) between two fused
    kernels, where products and sums fuse with what surrounds them.
    """
    aw, ax, ay, az = a[0], a[1], a[2], a[3]
    bw, bx, by, bz = b[0], b[1], b[2], b[3]
    return jnp.stack([aw * bw - (ax * bx + ay * by + az * bz),
                      aw * bx + bw * ax + (ay * bz - az * by),
                      aw * by + bw * ay + (az * bx - ax * bz),
                      aw * bz + bw * az + (ax * by - ay * bx)])


def quat_conj(q):
    return q * jnp.array([1.0, -1.0, -1.0, -1.0], q.dtype)


def quat_to_mat(q):
    """Rotation matrix of a unit quaternion: [4] -> [3, 3]."""
    w, x, y, z = q
    return jnp.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def mat_to_quat(m):
    """Unit quaternion of a rotation matrix: [3, 3] -> [4] with w >= 0.

    Shepperd's method: the largest of w, x, y, z is taken from the diagonal and
    the others from off-diagonal sums, so no branch divides by a small number.
    """
    t = jnp.trace(m)
    cands = jnp.stack([
        jnp.array([1 + t, m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]]),
        jnp.array([m[2, 1] - m[1, 2], 1 + 2 * m[0, 0] - t, m[0, 1] + m[1, 0], m[0, 2] + m[2, 0]]),
        jnp.array([m[0, 2] - m[2, 0], m[0, 1] + m[1, 0], 1 + 2 * m[1, 1] - t, m[1, 2] + m[2, 1]]),
        jnp.array([m[1, 0] - m[0, 1], m[0, 2] + m[2, 0], m[1, 2] + m[2, 1], 1 + 2 * m[2, 2] - t]),
    ])
    # The first of the largest, as argmax would pick, but by selects: batched,
    # an index into the candidates is a gather, a kernel of its own on a GPU.
    d0, d1, d2 = m[0, 0], m[1, 1], m[2, 2]
    q = jnp.where((t >= d0) & (t >= d1) & (t >= d2), cands[0],
                  jnp.where((d0 >= d1) & (d0 >= d2), cands[1], jnp.where(d1 >= d2, cands[2], cands[3])))
    q = q / norm(q)
    return jnp.where(q[0] < 0, -q, q)


def axis_angle(axis, angle):
    """Quaternion of a rotation by ``angle`` about unit ``axis``: [3], [] -> [4]."""
    half = 0.5 * angle
    return jnp.concatenate([jnp.cos(half)[None], jnp.sin(half) * axis])


def rotate(q, v):
    """Body vector -> world vector: [4], [3] -> [3]."""
    return mv(quat_to_mat(q), v)


def attitude_error(q, q_target):
    """Rotation vector taking the target frame to the body, in body axes: [3].

    Small-angle exact to second order; the sign is chosen for the short way round.
    """
    e = quat_mul(quat_conj(q_target), q)
    e = jnp.where(e[0] < 0, -e, e)
    return 2.0 * e[1:]


def pd_torque(q, w, q_target, inertia, bandwidth, torque_limit, dt, w_target=None):
    """Reaction-wheel torque of a critically damped PD law, saturated per axis.

    q: [4], w: [3] body rates, w_target: [3] the target's rates in body axes
    (zero if None; the damping acts on w - w_target), inertia: [3, 3] body-frame inertia, bandwidth:
    [] natural frequency (rad/s), torque_limit: [] N m per axis, dt: [] the
    step the torque will be held for. Gains scale with the inertia so every
    body gets the same closed-loop response. The damping acts on the rate at
    the end of the step (linearly implicit, like MuJoCo's implicit damping),
    which keeps it stable for bandwidth * dt beyond 1.
    Returns [3] body-frame torque.
    """
    w_rel = w if w_target is None else w - w_target
    w_end = w_rel / (1.0 + 2.0 * bandwidth * dt)
    demand = -mv(inertia, bandwidth ** 2 * attitude_error(q, q_target) + 2.0 * bandwidth * w_end)
    return jnp.clip(demand, -torque_limit, torque_limit)


def principal_frame(inertia):
    """Principal moments and axes of a body-frame inertia: [3, 3] -> ([3], [3, 3]).

    Moments ascending; columns of the returned matrix are the principal axes in
    body coordinates.
    """
    moments, axes = jnp.linalg.eigh(inertia)
    # A right-handed frame, so that axis rotations compose into proper rotations.
    axes = axes.at[:, 2].set(jnp.cross(axes[:, 0], axes[:, 1]))
    return moments, axes


def rotation_step(q, w, torque, moments, axes, dt, substeps: int = 1, control=None):
    """Advance attitude by dt under a body-fixed torque held constant.

    q: [4], w: [3] body rates, torque: [3] body frame, moments: [3] and axes:
    [3, 3] from ``principal_frame``. ``substeps`` (static) times: kick, free
    rotation split into exact rotations (principal axis 1 for 1/2 of the
    step, axis 3, axis 1 for 1/2, then about the momentum), kick.
    ``control``: None, or a feedback law (q [4], w [3], s [] time into the
    step, h [] one substep's length) -> [3] body torque, evaluated at the
    start of every substep and added to ``torque`` through it, so that the
    law is sampled at the integrator's rate rather than once per call.
    Returns (q, w).
    """
    l_p = mv(axes.T, w) * moments         # angular momentum, principal coordinates
    h = dt / substeps
    if control is None:
        kick = 0.5 * h * mv(axes.T, torque)
        def one(carry, _):
            return _kick_drift_kick(*carry, kick, moments, axes, h), None

        (q, l_p), _ = loops.scan(one, (q, l_p), None, length=substeps)
    else:
        def one(carry, k):
            q, l_p = carry
            tau = torque + control(q, mv(axes, l_p / moments), k * h, h)
            return _kick_drift_kick(q, l_p, 0.5 * h * mv(axes.T, tau), moments, axes, h), None

        (q, l_p), _ = loops.scan(one, (q, l_p), jnp.arange(substeps, dtype=jnp.float32))
    q = q / norm(q)
    return q, mv(axes, l_p / moments)


# The free rotation's split: T = |l|^2 / (2 I_2) + sum_i c_i l_i^2 / 2 with
# c_i = 1/I_i - 1/I_2, i.e. a sphere of the middle moment plus what the body
# has beyond it about its two other principal axes. The sphere's flow turns
# the body about l itself and commutes with the other two, so only those two
# (principal axis, fraction of the step) are split.
_SPLIT = ((0, 0.5), (2, 1.0), (0, 0.5))


def _about(q, l_p, i, h, rates, axes):
    """Exact flow of c_i l_i^2 / 2 (i a Python int, or a traced one inside a
    loop) for h seconds: the body turns about principal axis i at c_i l_i.
    rates: [3] the c_i. ([4], [3]) -> ([4], [3])."""
    theta = l_p[i] * rates[i] * h
    q = quat_mul(q, axis_angle(axes[:, i], theta))
    # The body turns by theta about e_i, so its momentum components turn by -theta.
    c, s = jnp.cos(theta), jnp.sin(theta)
    j, k = (i + 1) % 3, (i + 2) % 3
    lj, lk = l_p[j], l_p[k]
    if isinstance(i, int):
        # Built from its components rather than by .at[].set, a scatter that
        # a GPU compiler leaves as a kernel of its own.
        out = [None] * 3
        out[i], out[j], out[k] = l_p[i], c * lj + s * lk, -s * lj + c * lk
        return q, jnp.stack(out)
    return q, l_p.at[j].set(c * lj + s * lk).at[k].set(-s * lj + c * lk)


def _sphere(q, l_p, h, moments, axes):
    """Exact flow of |l|^2 / (2 I_2) for h seconds: the body turns about its
    own momentum at |l| / I_2, which leaves l_p fixed. [4] -> [4]."""
    size = norm(l_p)
    axis = mv(axes, l_p / jnp.maximum(size, 1e-30))
    return quat_mul(q, axis_angle(axis, size * h / moments[1]))


def _kick_drift_kick(q, l_p, kick, moments, axes, dt):
    l_p = l_p + kick
    rates = 1.0 / moments - 1.0 / moments[1]
    if loops.unrolled():
        # Static axes: every index below is a constant, not a gather.
        for i, f in _SPLIT:
            q, l_p = _about(q, l_p, i, f * dt, rates, axes)
    else:
        def about(carry, axis_and_h):
            return _about(*carry, *axis_and_h, rates, axes), None

        order = jnp.array([i for i, _ in _SPLIT])
        split = jnp.array([f for _, f in _SPLIT]) * dt
        (q, l_p), _ = jax.lax.scan(about, (q, l_p), (order, split))
    return _sphere(q, l_p, dt, moments, axes), l_p + kick
