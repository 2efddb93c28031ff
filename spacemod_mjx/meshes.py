"""A body as triangle meshes: one box per module in its colour, and a cone on
every nozzle pointing along its exhaust, for GLB (viewers, Blender), STL
(printing; one solid, no colour) and a PNG picture with a legend.

Coordinates are the genome frame in metres: the root module's centre at the
origin, axes along the genome's faces.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from spacemod_mjx import genome as G
from spacemod_mjx import mjcf, morphology
from spacemod_mjx.config import MorphologyConfig
from spacemod_mjx.io import atomic_write, save_figure

NOZZLE_RGBA = (0.25, 0.25, 0.25, 1.0)


def _rgba255(rgba) -> np.ndarray:
    return np.round(np.asarray(rgba) * 255).astype(np.uint8)


def _nozzle(pos, exhaust, edge: float) -> trimesh.Trimesh:
    """A cone with its apex on the operative face, opening outward along ``exhaust``."""
    height, radius = 0.3 * edge, 0.25 * edge
    cone = trimesh.creation.cone(radius=radius, height=height)    # base at z = 0, apex at +z
    cone.apply_transform(trimesh.transformations.rotation_matrix(np.pi, [1.0, 0.0, 0.0]))
    cone.apply_translation([0.0, 0.0, height])                    # apex at 0, base at +height
    align = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], exhaust)
    cone.apply_transform(align)
    cone.apply_translation(pos)
    return cone


def body_scene(g: G.Genome, morph: MorphologyConfig = MorphologyConfig()) -> trimesh.Scene:
    """The body of host genome ``g``: geometry ``module_<i>_<type>`` for every
    module and ``nozzle_<i>`` for every propulsion module's nozzle."""
    centres = np.asarray(morphology.module_centres(g, morph), np.float64)
    live, types = np.asarray(g.live), np.asarray(g.types)
    th = morphology.thrusters(g, morph)
    mask, pos, exhaust = (np.asarray(x, np.float64) for x in (th.mask, th.pos, th.exhaust))
    edge = morph.module_edge
    scene = trimesh.Scene()
    for i in np.flatnonzero(live):
        box = trimesh.creation.box(extents=(edge, edge, edge))
        box.apply_translation(centres[i])
        box.visual.face_colors = _rgba255(mjcf.RGBA[int(types[i])])
        scene.add_geometry(box, geom_name=f"module_{i}_{G.MODULE_TYPES[int(types[i])]}")
        if mask[i]:
            cone = _nozzle(pos[i], exhaust[i], edge)
            cone.visual.face_colors = _rgba255(NOZZLE_RGBA)
            scene.add_geometry(cone, geom_name=f"nozzle_{i}")
    return scene


def write(scene: trimesh.Scene, path, file_type: str) -> None:
    """Write ``scene`` as ``file_type`` ("glb" or "stl"), atomically."""
    if file_type == "glb":
        data = scene.export(file_type="glb")
    elif file_type == "stl":
        data = trimesh.util.concatenate(list(scene.geometry.values())).export(file_type="stl")
    else:
        raise ValueError(f"file_type must be 'glb' or 'stl', got {file_type!r}")
    atomic_write(Path(path), lambda tmp: Path(tmp).write_bytes(data))


def draw(ax, scene: trimesh.Scene, title: str = "", legend: bool = True) -> None:
    """Draw ``scene`` on a matplotlib 3-D axis ``ax`` in a three-quarter view,
    with a legend of its module types. Faces are shaded by their angle to a
    light from the viewer's upper left."""
    from matplotlib.patches import Patch
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    light = np.array([-0.4, -0.6, 0.7])
    light /= np.linalg.norm(light)
    present, triangles, colours = set(), [], []
    for name, mesh in scene.geometry.items():
        shade = 0.55 + 0.45 * np.clip(mesh.face_normals @ light, 0.0, 1.0)
        triangles.append(mesh.triangles)
        colours.append(mesh.visual.face_colors[:, :3] / 255.0 * shade[:, None])
        if name.startswith("module_"):
            present.add(name.split("_", 2)[2])
    # One collection, so that matplotlib orders every triangle by depth, not
    # every module as a whole.
    ax.add_collection3d(Poly3DCollection(np.concatenate(triangles), facecolors=np.concatenate(colours),
                                         edgecolors="none"))
    lo, hi = scene.bounds
    mid, half = (lo + hi) / 2, (hi - lo).max() / 2 * 1.05
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=25, azim=-55)
    ax.set_axis_off()
    if legend:
        handles = [Patch(color=mjcf.RGBA[k][:3], label=t) for k, t in enumerate(G.MODULE_TYPES) if t in present]
        if any(n.startswith("nozzle_") for n in scene.geometry):
            handles.append(Patch(color=NOZZLE_RGBA[:3], label="nozzle"))
        ax.legend(handles=handles, loc="upper left", frameon=False, fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)


def write_png(scene: trimesh.Scene, path, title: str = "", size_px: int = 900) -> None:
    """A three-quarter view of ``scene`` with a legend of its module types, as
    a PNG (matplotlib, so no display or GL is needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(size_px / 150, size_px / 150), dpi=150)
    draw(fig.add_subplot(projection="3d"), scene, title)
    fig.subplots_adjust(0, 0, 1, 0.95)
    save_figure(fig, path)
