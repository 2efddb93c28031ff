"""Headless rollout videos: one episode of a body, rendered off-screen with
``mujoco.Renderer`` and written as MP4 by mediapy with imageio-ffmpeg's own
ffmpeg binary.

The camera sits in the local orbital frame (``orbit.lvlh``) and follows the
pursuer: the body turns as its attitude does relative to that frame, a plume
grows from every nozzle in proportion to its throttle, and the evader is
drawn at its true direction, at its true distance once that is under
``EVADER_SHOWN_WITHIN``, else at that distance (the overlay gives the truth).
"""

from __future__ import annotations

import contextlib
import dataclasses
import warnings
from pathlib import Path
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from spacemod_mjx import attitude, mjcf, orbit, physics, reference

EVADER_SHOWN_WITHIN = 2.5   # m
PLUME_LENGTH = 0.6          # m at full throttle
PLUME_RGBA = (1.0, 0.55, 0.1, 0.85)


@dataclasses.dataclass(frozen=True)
class Track:
    """One episode, one row per control step (T steps, M slots).

    q: [T, 4] body attitude relative to the local frame; rel: [T, 3] m evader
    minus pursuer, local frame; throttle: [T, M] per slot during the burn;
    time, distance, fuel: [T] s, m, kg; success: bool, the episode's outcome;
    tank: kg of propellant the body carries; pursuer, evader: [T, 3] m,
    positions relative to the free-flying reference point, in its local frame
    (radial, along-track, orbit normal).
    """

    q: np.ndarray
    rel: np.ndarray
    pursuer: np.ndarray
    evader: np.ndarray
    throttle: np.ndarray
    time: np.ndarray
    distance: np.ndarray
    fuel: np.ndarray
    success: bool
    tank: float


def track(env, control, key) -> Track:
    """Run one episode of ``env`` under ``control(state) -> action [3]`` up to its end."""
    return tracker(env, control)(key)


def tracker(env, control) -> Callable[[jax.Array], Track]:
    """:func:`track` as a function of the key alone, compiled once for every
    episode it flies."""
    phys = env.phys

    def one(s, _):
        sim = s.pipeline_state
        t = sim.steps.astype(jnp.float32) * phys.control_interval
        frame = physics.guidance_frame(sim.ref, t, phys)
        action = control(s)
        u = physics.throttles(env.body, sim.q, env.demand(action), frame)
        s2 = env.step(s, action)
        sim2 = s2.pipeline_state
        t2 = sim2.steps.astype(jnp.float32) * phys.control_interval
        local = orbit.lvlh(sim2.ref, t2)
        q = attitude.quat_mul(attitude.mat_to_quat(local), sim2.q)
        rel = -physics.local_relative_state(sim2, phys)[0]
        row = (q, rel, local @ sim2.pursuer.rho, local @ sim2.evader.rho, u, t2, s2.metrics["distance"],
               s2.metrics["fuel_used"], s2.metrics["success"], s2.done)
        return s2, row

    # The reset inside the program: run eagerly, its MJX pass compiled op by
    # op, hundreds of small programs (a report of the test run took 37 s
    # that way, 17 s this way, on a 2-core CPU under a profiler).
    rollout = jax.jit(lambda k: jax.lax.scan(one, env.reset(k), None, length=env.task.episode_steps)[1])

    def fly(key) -> Track:
        q, rel, p, e, u, t, dist, fuel, success, done = (np.asarray(x) for x in rollout(key))
        end = int(np.argmax(done > 0)) + 1 if (done > 0).any() else len(done)
        return Track(q=q[:end], rel=rel[:end], pursuer=p[:end], evader=e[:end], throttle=u[:end], time=t[:end],
                     distance=dist[:end], fuel=fuel[:end], success=bool(success[:end].max() > 0),
                     tank=float(env.body.impulse_budget) / (phys.specific_impulse * orbit.G0))
    return fly


def reference_control(env):
    """The hand-made law of reference.py as a control (what a body without a policy flies)."""
    return lambda s: env.action_for(reference.action(env, s.pipeline_state))


def _add_plume(scene, pos, direction, length):
    import mujoco

    if scene.ngeom >= scene.maxgeom or length <= 1e-3:
        return
    z = direction / np.linalg.norm(direction)
    x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    mat = np.stack([x, np.cross(z, x), z], axis=1)
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.array([0.05, 0.5 * length, 0.0]),
                        pos + 0.5 * length * z, mat.reshape(-1), np.asarray(PLUME_RGBA, np.float32))
    scene.ngeom += 1


def frames(g, tr: Track, morph, phys, size=(480, 640)) -> np.ndarray:
    """Render every row of ``tr`` for host genome ``g``: uint8 [T, H, W, 3]."""
    import mujoco
    from PIL import Image, ImageDraw

    model = mujoco.MjModel.from_xml_string(mjcf.standalone_xml(g, morph, phys, name="robot"))
    data = mujoco.MjData(model)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, size[1])
    model.vis.global_.offheight = max(model.vis.global_.offheight, size[0])
    # The model has no lights of its own: a bright headlight, as in the viewer.
    model.vis.headlight.ambient[:] = 0.35
    model.vis.headlight.diffuse[:] = 0.75
    model.vis.headlight.specular[:] = 0.2
    renderer = mujoco.Renderer(model, *size)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = 0.0
    cam.distance, cam.elevation = 6.5, -25.0
    slots = {}
    for a in range(model.nu):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
        if name and name.startswith("thrust_"):
            slots[int(name.split("_")[1])] = model.actuator_trnid[a, 0]
    out = []
    for k in range(len(tr.time)):
        data.qpos[mjcf.ROBOT_QPOS] = np.concatenate([np.zeros(3), tr.q[k]])
        d = float(np.linalg.norm(tr.rel[k]))
        shown = tr.rel[k] / max(d, 1e-9) * min(d, EVADER_SHOWN_WITHIN)
        data.qpos[mjcf.EVADER_QPOS] = np.concatenate([shown, [1.0, 0.0, 0.0, 0.0]])
        mujoco.mj_forward(model, data)
        cam.azimuth = 135.0 + 0.5 * k   # a slow turn, so that depth reads
        renderer.update_scene(data, cam)
        for slot, site in slots.items():
            # The site's z axis is the exhaust direction.
            _add_plume(renderer.scene, data.site_xpos[site], data.site_xmat[site].reshape(3, 3)[:, 2],
                       PLUME_LENGTH * float(tr.throttle[k, slot]))
        img = Image.fromarray(renderer.render())
        draw = ImageDraw.Draw(img)
        far = "" if d <= EVADER_SHOWN_WITHIN else " (evader drawn nearer)"
        draw.text((10, 8), f"t = {tr.time[k]:6.0f} s   distance {d / 1e3:8.3f} km{far}", fill=(255, 255, 255))
        draw.text((10, 24), f"fuel used {tr.fuel[k]:.2f} of {tr.tank:.2f} kg", fill=(255, 255, 255))
        if k == len(tr.time) - 1:
            draw.text((10, 40), "captured" if tr.success else "not captured", fill=(255, 220, 80))
        out.append(np.asarray(img))
    renderer.close()
    return np.stack(out)


@contextlib.contextmanager
def _ffmpeg_fork():
    """JAX warns about every fork; these only start the ffmpeg binary."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


def write_mp4(path, video: np.ndarray, fps: int = 12) -> None:
    """uint8 [T, H, W, 3] -> H.264 MP4 at ``path``, with imageio-ffmpeg's own
    ffmpeg (no system ffmpeg needed).

    mediapy's writer passes ``-vsync``, which the ffmpeg 7+ that imageio-ffmpeg
    ships no longer accepts, so frames go to imageio-ffmpeg's writer. The file
    is written beside ``path`` under a temporary name ending in .mp4 (ffmpeg
    picks the container from it) and renamed over ``path``.
    """
    import os

    import imageio_ffmpeg

    path = Path(path)
    tmp = path.with_name(f".{path.stem}.partial.mp4")
    h, w = video.shape[1:3]
    try:
        with _ffmpeg_fork():
            writer = imageio_ffmpeg.write_frames(str(tmp), (w, h), fps=fps, codec="libx264", pix_fmt_out="yuv420p",
                                                 macro_block_size=16, quality=7)
            writer.send(None)
        for frame in video:
            writer.send(np.ascontiguousarray(frame))
        writer.close()
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def read_mp4(path) -> np.ndarray:
    """The frames of an MP4 as uint8 [T, H, W, 3] (for checking a video)."""
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    with _ffmpeg_fork():
        meta = next(reader)
    w, h = meta["size"]
    return np.stack([np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader])
