"""Offline meshcat animations of the arm, for the book's pages.

:func:`animate` turns a joint trajectory into an HTML file: the iiwa's
visual meshes (their light copies, :func:`light_mesh`), one animation
keyframe per displayed frame, an optional "ink" trace of the pen tip that
appears as the pen moves, the writing pad, a floor under the robot and any
extra reference lines, seen by default from a camera framed on the pad
(:func:`camera_view`). The scene is embedded in the file; meshcat's viewer
script is shared by all pages of a folder (:func:`write_viewer_script`), so
a page plays offline when opened from disk or when a book page shows it in
an ``<iframe>`` (:func:`embed`), and weighs 0.5-1.3 MB instead of 2.2-3.3 MB.

meshcat builds the scene in a server process; :func:`meshcat_visualizer`
starts one and always stops it again, also when building the scene fails, so
no ``meshcat-server`` outlives a notebook run.
"""
from __future__ import annotations

import base64
import contextlib
import html
import io
import json
import os
import re
import warnings
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from lfdtext._extras import require
from lfdtext.persistence import atomic_write
from lfdtext.validation import check_array, check_float, check_int

pin = require("pinocchio", "robot")   # ImportErrors naming the extra if missing
with warnings.catch_warnings():  # meshcat's server module raises a DeprecationWarning on import
    warnings.simplefilter("ignore", DeprecationWarning)
    require("meshcat", "robot")
    import meshcat.animation
    import meshcat.geometry as mg
    import umsgpack   # meshcat's message format (one of its dependencies)

__all__ = [
    "meshcat_visualizer",
    "shutdown_visualizer",
    "animate",
    "animation_dir",
    "embed",
    "keyframe_indices",
    "camera_view",
    "light_mesh",
    "write_viewer_script",
]

#: Colour of the ink trace (dark blue), the pad and the reference lines.
INK_COLOR = 0x1B2A80
PAD_COLOR = 0xF4F1E8
LINE_COLOR = 0xD62728
FLOOR_COLOR = 0xE6E6E6
GRID_COLOR = 0xAAAAAA
#: Side (m) of the floor drawn under the robot, and its grid spacing (m).
FLOOR_SIZE = 2.4
FLOOR_GRID = 0.1


# --------------------------------------------------------------------------
# the server
# --------------------------------------------------------------------------
def shutdown_visualizer(vis: Any) -> None:
    """Stop the server process behind a :class:`meshcat.Visualizer` (idempotent)."""
    window = getattr(vis, "window", None)
    proc = getattr(window, "server_proc", None)
    if proc is None:
        return
    if proc.poll() is None:
        proc.kill()
    proc.wait()
    for stream in (proc.stdout, proc.stderr):
        if stream is not None:
            stream.close()
    sock = getattr(window, "zmq_socket", None)
    if sock is not None:
        sock.close(linger=0)


@contextlib.contextmanager
def meshcat_visualizer() -> Iterator[Any]:
    """A fresh :class:`meshcat.Visualizer` whose server is shut down on exit.

    The server is killed when the ``with`` block ends, whether it ends
    normally or by an exception, so notebooks executed by nbval or the book
    build leave no ``meshcat-server`` process behind.

    Yields
    ------
    meshcat.Visualizer
        Connected to its own, freshly started server.

    Examples
    --------
    >>> with meshcat_visualizer() as vis:            # doctest: +SKIP
    ...     vis["box"].set_object(meshcat.geometry.Box([0.1, 0.1, 0.1]))
    ...     page = vis.static_html()
    """
    vis = None
    try:
        # the constructor prints the server's local URL: of no use on a book page
        with contextlib.redirect_stdout(io.StringIO()):
            vis = meshcat.Visualizer()
        yield vis
    finally:
        if vis is not None:
            shutdown_visualizer(vis)


# --------------------------------------------------------------------------
# time base
# --------------------------------------------------------------------------
def keyframe_indices(n_samples: int, dt: float, max_fps: float = 30.0) -> tuple[np.ndarray, float]:
    """Samples to show as keyframes, and the frame rate that keeps the duration.

    Every ``step``-th sample is kept, ``step = ceil(1 / (dt * max_fps))``, and
    the last sample is always kept, so the animation lasts ``(n - 1) * dt``.

    Parameters
    ----------
    n_samples : int
        Number of trajectory samples (>= 2).
    dt : float
        Sampling period in seconds.
    max_fps : float, default 30
        Upper bound of the displayed frame rate.

    Returns
    -------
    indices : ndarray of int
        Increasing sample indices, first 0 and last ``n_samples - 1``.
    fps : float
        Frames per second of the kept samples (``1 / (dt * step)``).
    """
    n = check_int(n_samples, "n_samples", minimum=2)
    dt = check_float(dt, "dt", minimum=0.0, strict_minimum=True)
    max_fps = check_float(max_fps, "max_fps", minimum=0.0, strict_minimum=True)
    step = max(1, int(np.ceil(1.0 / (dt * max_fps) - 1e-9)))
    idx = np.arange(0, n, step)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx, 1.0 / (dt * step)


# --------------------------------------------------------------------------
# scene pieces
# --------------------------------------------------------------------------
def _rgb_hex(rgba: Sequence[float]) -> int:
    r, g, b = (int(round(255 * float(np.clip(c, 0.0, 1.0)))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def light_mesh(mesh_path: str | os.PathLike) -> Path:
    """The light copy of a visual mesh, if there is one, else the mesh itself.

    A mesh ``FOLDER/NAME.obj`` has its light copy at ``FOLDER_light/NAME.obj``
    (for the iiwa: ``data/robots/kuka_iiwa/meshes_light``, made from the
    originals by ``data/robots/decimate_meshes.py``: 30 % of the triangles,
    14,757 -> 4,423 in all, positions to 0.1 mm, 889 kB -> 257 kB of OBJ text).
    The pages embed the meshes, so this is most of a page's weight.
    """
    path = Path(mesh_path)
    light = path.parent.with_name(path.parent.name + "_light") / path.name
    return light if light.is_file() else path


def _geometry(gobj: Any) -> tuple[Any, np.ndarray]:
    """A meshcat geometry for a pinocchio GeometryObject, and its 4x4 local transform."""

    mesh_path = str(getattr(gobj, "meshPath", "") or "")
    local = np.eye(4)
    local[:3, :3] = np.diag(np.asarray(getattr(gobj, "meshScale", np.ones(3)), dtype=float))
    suffix = Path(mesh_path).suffix.lower()
    if suffix == ".obj":
        return mg.ObjMeshGeometry.from_file(str(light_mesh(mesh_path))), local
    if suffix == ".stl":
        return mg.StlMeshGeometry.from_file(mesh_path), local
    if suffix == ".dae":
        return mg.DaeMeshGeometry.from_file(mesh_path), local
    geom = gobj.geometry
    kind = type(geom).__name__
    if kind == "Box":
        return mg.Box(list(2.0 * np.asarray(geom.halfSide))), np.eye(4)
    if kind == "Sphere":
        return mg.Sphere(float(geom.radius)), np.eye(4)
    if kind in ("Cylinder", "Capsule"):
        h = float(geom.halfLength)
        return _segment_cylinder(np.array([0.0, 0.0, -h]), np.array([0.0, 0.0, h]),
                                 float(geom.radius))
    raise ValueError(f"arm.visual_model: cannot display geometry {gobj.name!r} of type {kind}")


def _segment_cylinder(a: np.ndarray, b: np.ndarray, radius: float) -> tuple[Any, np.ndarray]:
    """A cylinder from point ``a`` to ``b`` (in some frame), with its placement."""

    axis = b - a
    length = float(np.linalg.norm(axis))
    y = axis / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, y, z])
    T[:3, 3] = 0.5 * (a + b)
    return mg.Cylinder(length, radius), T


def _matrix(placement: Any) -> np.ndarray:
    return np.asarray(placement.homogeneous, dtype=float)


def _pad_box(pad: Any) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Centre, rotation (columns: u axis, v axis, normal), width and height of the pad."""
    if hasattr(pad, "corners"):
        world = np.asarray(pad.corners(), dtype=float)
    else:
        w, h = (float(s) for s in np.asarray(pad.size, dtype=float).reshape(2))
        uv = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2
        world = np.asarray(pad.to_world(uv), dtype=float)
    centre = world.mean(axis=0)
    u_axis, v_axis = world[1] - world[0], world[3] - world[0]
    width, height = float(np.linalg.norm(u_axis)), float(np.linalg.norm(v_axis))
    n = np.asarray(pad.normal, dtype=float).reshape(3)
    n = n / np.linalg.norm(n)
    u_hat = u_axis / width
    v_hat = np.cross(n, u_hat)
    return centre, np.column_stack([u_hat, v_hat, n]), width, height


def _ink_pieces(points: np.ndarray, touching: np.ndarray, chunk_bounds: np.ndarray,
                spacing: float) -> list[tuple[int, np.ndarray]]:
    """Resampled ink dots per chunk: list of (chunk number, (m, 3) dots).

    A segment between samples i and i+1 is inked when both samples touch.
    Dots are spaced at most ``spacing`` apart so they read as a solid stroke.
    """
    pieces = []
    for k in range(len(chunk_bounds) - 1):
        lo, hi = int(chunk_bounds[k]), int(chunk_bounds[k + 1])
        seg = np.arange(lo, hi)
        seg = seg[touching[seg] & touching[seg + 1]]
        if seg.size == 0:
            continue
        a, b = points[seg], points[seg + 1]
        n_sub = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / spacing)).astype(int)
        s = np.concatenate([np.arange(m) / m for m in n_sub])
        rep = np.repeat(np.arange(seg.size), n_sub)
        dots = a[rep] + s[:, None] * (b - a)[rep]
        dots = np.vstack([dots, b[-1:]])
        pieces.append((k, dots))
    return pieces


# --------------------------------------------------------------------------
# the animation
# --------------------------------------------------------------------------
def animate(
    arm: Any,
    q: Any,
    dt: float,
    path: str | os.PathLike,
    *,
    trace: bool = True,
    trace_frame: str = "pen_tip",
    pad: Any = None,
    extra_lines: Sequence[Any] | None = None,
    repetitions: int | None = None,
    title: str | None = None,
    max_fps: float = 30.0,
    contact_tolerance: float = 0.002,
    ink_width: float = 0.006,
    max_ink_pieces: int = 240,
    target: Any = None,
    camera_offset: Sequence[float] | None = None,
    show_gui: bool = False,
) -> Path:
    """Write a self-contained HTML page that plays the arm following ``q``.

    Parameters
    ----------
    arm : Arm
        The robot (:func:`lfdtext.robot.iiwa`): its ``model`` and
        ``visual_model`` give the links' meshes and placements, its
        ``forward_kinematics`` the traced frame.
    q : array_like of shape (N, nq)
        Joint trajectory sampled every ``dt`` seconds (N >= 2).
    dt : float
        Sampling period in seconds; the animation lasts ``(N - 1) * dt``.
    path : path-like
        Output HTML file (parent folders are created).
    trace : bool, default True
        Draw the path of ``trace_frame`` as ink that appears as the frame
        moves. With a ``pad``, only where the frame touches the pad (within
        ``contact_tolerance``), so pen lifts leave no ink.
    trace_frame : str, default "pen_tip"
        Frame whose path is traced.
    pad : WritingPad, optional
        Drawn as a thin board; also decides where ink is laid.
    extra_lines : sequence of array_like of shape (M, 3), optional
        Static polylines in world coordinates (e.g. the target path).
    repetitions : int, optional
        How often the animation plays; ``None`` (default) loops forever.
    title : str, optional
        Caption shown in the page's top-left corner.
    max_fps : float, default 30
        Upper bound of the keyframe rate (samples are subsampled to it,
        keeping the duration).
    contact_tolerance : float, default 0.002
        Distance (m) from the pad's surface within which the pen inks.
    ink_width : float, default 0.006
        Size (m) of the ink dots.
    max_ink_pieces : int, default 240
        Upper bound on the separately appearing pieces of ink.
    target : array_like of shape (3,), optional
        Point the camera looks at and orbits about. Default: the centre of
        the ``pad``; without a pad, halfway between the middle of the traced
        path and the robot's shoulder.
    camera_offset : sequence of 3 float, optional
        Camera position relative to ``target``, in world axes (m). Default:
        with a pad, :func:`camera_view`'s framing of the pad (the characters
        legible at the default view); without one, ``(0.35, -0.85, 0.6)``.
    show_gui : bool, default False
        Keep meshcat's control panel open (play/pause/time scrubber). Closed,
        it is a bar at the top right; the ``title`` sits at the bottom left,
        so neither covers the other at any width.

    Notes
    -----
    The page loads meshcat's viewer from ``meshcat-viewer.js`` beside it
    (written there once by :func:`write_viewer_script`, with its licence
    notes), so the 0.85 MB script is not repeated in every page; the page
    still works offline, from ``file://`` as from the built book. The
    keyframes are stored in single precision (float32: 0.1 µm at 1 m), the
    meshes are the light copies of :func:`light_mesh`. Together the book's six
    pages weigh 0.49-1.25 MB instead of 2.2-3.3 MB (the 63-s poem is the largest).

    Returns
    -------
    pathlib.Path
        The written file.

    Raises
    ------
    ValueError
        For a trajectory of the wrong shape, outside finite numbers, an
        unknown ``trace_frame`` or a bad option.
    """
    model, vmodel = arm.model, arm.visual_model
    q = check_array(q, "q", ndim=2, n_columns=model.nq, min_rows=2)
    dt = check_float(dt, "dt", minimum=0.0, strict_minimum=True)
    max_fps = check_float(max_fps, "max_fps", minimum=0.0, strict_minimum=True)
    contact_tolerance = check_float(contact_tolerance, "contact_tolerance", minimum=0.0)
    ink_width = check_float(ink_width, "ink_width", minimum=0.0, strict_minimum=True)
    max_ink_pieces = check_int(max_ink_pieces, "max_ink_pieces", minimum=1)
    if repetitions is not None:
        repetitions = check_int(repetitions, "repetitions", minimum=1)
    if trace and not model.existFrame(trace_frame):
        raise ValueError(f"trace_frame {trace_frame!r} is not a frame of arm.model")
    lines = [check_array(line, f"extra_lines[{i}]", ndim=2, n_columns=3, min_rows=2)
             for i, line in enumerate(extra_lines or [])]
    path = Path(path)

    idx, fps = keyframe_indices(q.shape[0], dt, max_fps)
    placements = _placements(model, vmodel, q, idx)
    tip, target = _trace_and_target(arm, q, trace or target is None, trace_frame, target,
                                    has_pad=pad is not None)

    anim = meshcat.animation.Animation(default_framerate=fps)
    with meshcat_visualizer() as vis:
        view = camera_view(pad=pad, target=target, camera_offset=camera_offset,
                           grid_height=_base_height(vmodel, placements[0]))
        root = vis["lfd"]
        vis["/Grid"].set_property("visible", False)   # replaced by a floor under the robot
        vis["/Axes"].set_property("visible", False)
        _add_floor(root, view)
        _add_links(root, vmodel, placements, anim)
        # a pen, when the model has a tool frame but no geometry for it
        if model.existFrame(trace_frame) and not any(
                "pen" in gobj.name.lower() for gobj in vmodel.geometryObjects):
            _add_pen(vis, root, model, q, idx, anim, trace_frame)
        if pad is not None:
            _add_pad(root, pad)
        for i, line in enumerate(lines):
            root["lines"][f"line_{i}"].set_object(
                mg.Line(mg.PointsGeometry(line.T), mg.LineBasicMaterial(color=LINE_COLOR)))
        if trace and tip is not None:
            _add_ink(root, anim, tip, idx, pad, contact_tolerance=contact_tolerance,
                     ink_width=ink_width, max_ink_pieces=max_ink_pieces)
        vis.set_animation(anim, play=True,
                          repetitions=10**9 if repetitions is None else repetitions)
        page = vis.static_html()

    page = _finish_page(page, title=title, show_gui=show_gui, view=view)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_viewer_script(path.parent)
    atomic_write(path, lambda fh: fh.write(page.encode("utf-8")))
    return path


def _placements(model: Any, vmodel: Any, q: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Link placements at the keyframes ``q[idx]`` (Pinocchio), one 4x4 per
    keyframe and geometry."""
    data, vdata = model.createData(), pin.GeometryData(vmodel)
    placements = np.empty((idx.size, vmodel.ngeoms, 4, 4))
    for f, i in enumerate(idx):
        pin.forwardKinematics(model, data, q[i])
        pin.updateGeometryPlacements(model, data, vmodel, vdata)
        for g in range(vmodel.ngeoms):
            placements[f, g] = _matrix(vdata.oMg[g])
    return placements


def _trace_and_target(arm: Any, q: np.ndarray, need_tip: bool, trace_frame: str,
                      target: Any, has_pad: bool = False) -> tuple[np.ndarray | None, Any]:
    """The path of ``trace_frame`` (if asked for and the frame exists) and the
    checked camera target (default without a pad: halfway between the middle
    of the traced path and the robot's shoulder; with a pad ``None``, for
    :func:`camera_view` to put at the pad's centre)."""
    tip = None
    if need_tip and arm.model.existFrame(trace_frame):
        tip = np.asarray(arm.forward_kinematics(q, frame=trace_frame)[0], dtype=float)
    if target is None and has_pad:
        return tip, None
    if target is None:
        shoulder = np.array([0.0, 0.0, 0.5])
        centre = 0.5 * (tip.min(0) + tip.max(0)) if tip is not None else np.array([0.5, 0.0, 0.3])
        target = 0.5 * (centre + shoulder)
    target = check_array(target, "target", ndim=1)
    if target.shape != (3,):
        raise ValueError(f"target must hold 3 numbers, got shape {target.shape}")
    return tip, target


def _add_links(root: Any, vmodel: Any, placements: np.ndarray, anim: Any) -> None:
    """The robot's links: geometry in a child node, the animated transform on the parent."""
    for g, gobj in enumerate(vmodel.geometryObjects):
        geom, local = _geometry(gobj)
        colour = _rgb_hex(getattr(gobj, "meshColor", (0.7, 0.7, 0.7, 1.0)))
        node = root["robot"][gobj.name]
        node["geometry"].set_object(geom, mg.MeshPhongMaterial(color=colour, reflectivity=0.4))
        if not np.allclose(local, np.eye(4)):
            node["geometry"].set_transform(local)
        node.set_transform(placements[0, g])
        for f in range(placements.shape[0]):
            with anim.at_frame(node, f) as frame:
                frame.set_transform(placements[f, g])


def _add_floor(root: Any, view: dict) -> None:
    """A light floor with a 10-cm grid at the foot of the base, ``FLOOR_SIZE``
    square, centred halfway between the base (the world origin) and the target."""
    z = view["grid_height"]
    centre = 0.5 * np.asarray(view["target"][:2], dtype=float)
    half = 0.5 * FLOOR_SIZE
    T = np.eye(4)
    T[:3, 3] = [centre[0], centre[1], z - 0.001]
    root["floor"]["board"].set_object(mg.Box([FLOOR_SIZE, FLOOR_SIZE, 0.002]),
                                      mg.MeshLambertMaterial(color=FLOOR_COLOR))
    root["floor"]["board"].set_transform(T)
    ticks = np.arange(-half, half + 1e-9, FLOOR_GRID)
    ends = []
    for t in ticks:
        ends += [[t, -half], [t, half], [-half, t], [half, t]]
    ends = np.asarray(ends) + centre
    pts = np.column_stack([ends, np.full(len(ends), z + 0.0005)])
    root["floor"]["grid"].set_object(mg.LineSegments(
        mg.PointsGeometry(pts.T.astype(np.float32)), mg.LineBasicMaterial(color=GRID_COLOR)))


def _add_pad(root: Any, pad: Any) -> None:
    """The writing pad as a thin board whose top face is the pad's plane."""
    centre, R, width, height = _pad_box(pad)
    thickness = 0.01
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = centre - 0.5 * (thickness + 0.0005) * R[:, 2]
    root["pad"].set_object(mg.Box([width, height, thickness]),
                           mg.MeshLambertMaterial(color=PAD_COLOR))
    root["pad"].set_transform(T)


def _add_ink(root: Any, anim: Any, tip: np.ndarray, idx: np.ndarray, pad: Any, *,
             contact_tolerance: float, ink_width: float, max_ink_pieces: int) -> None:
    """The traced path as ink dots appearing piece by piece as the pen moves;
    with a pad, only where the pen touches it (within ``contact_tolerance``)."""
    if pad is not None:
        origin = np.asarray(pad.to_world(np.zeros((1, 2))), dtype=float).reshape(3)
        normal = np.asarray(pad.normal, dtype=float).reshape(3)
        normal = normal / np.linalg.norm(normal)
        touching = np.abs((tip - origin) @ normal) <= contact_tolerance
        lift = normal * 0.6 * ink_width  # dots rest on the pad, not in it
    else:
        touching = np.ones(tip.shape[0], dtype=bool)
        lift = np.zeros(3)
    n_frames = idx.size
    last = float(n_frames - 1)
    n_pieces = min(max_ink_pieces, n_frames - 1)
    chunk = np.unique(np.round(np.linspace(0, n_frames - 1, n_pieces + 1)).astype(int))
    bounds = idx[chunk]
    for k, dots in _ink_pieces(tip + lift, touching, bounds, 0.35 * ink_width):
        node = root["ink"][f"piece_{k:04d}"]
        node["dots"].set_object(
            mg.Points(mg.PointsGeometry(dots.T.astype(np.float32)),
                      _OneColourPoints(size=ink_width, color=INK_COLOR)))
        appear = float(chunk[k + 1])
        with anim.at_frame(node, 0) as frame:
            frame.set_property("visible", "boolean", False)
        with anim.at_frame(node, appear) as frame:
            frame.set_property("visible", "boolean", True)
        if appear < last:
            with anim.at_frame(node, last) as frame:
                frame.set_property("visible", "boolean", True)


class _OneColourPoints(mg.PointsMaterial):
    """Points all of the material's colour: no per-point colours to embed."""

    def lower(self, object_data: Any) -> dict:
        data = super().lower(object_data)
        data["vertexColors"] = False
        return data


def _add_pen(vis: Any, root: Any, model: Any, q: np.ndarray, idx: np.ndarray,
             anim: Any, frame_name: str) -> None:
    """A slim cylinder from the tool frame's parent link to the tool frame."""

    fid = model.getFrameId(frame_name)
    frame = model.frames[fid]
    tip_local = np.asarray(frame.placement.translation, dtype=float)
    length = float(np.linalg.norm(tip_local))
    if length < 1e-6:
        return
    pen_len = min(length, 0.15)
    start = tip_local - pen_len * tip_local / length
    geom, T_local = _segment_cylinder(start, tip_local, 0.006)
    data = model.createData()
    node = root["robot"]["pen"]
    node["geometry"].set_object(geom, mg.MeshPhongMaterial(color=0x333333))
    node["geometry"].set_transform(T_local)
    joint = frame.parentJoint if hasattr(frame, "parentJoint") else frame.parent
    for f, i in enumerate(idx):
        pin.forwardKinematics(model, data, q[i])
        with anim.at_frame(node, f) as af:
            af.set_transform(_matrix(data.oMi[joint]))
        if f == 0:
            node.set_transform(_matrix(data.oMi[joint]))


def _finish_page(page: str, *, title: str | None, show_gui: bool, view: dict) -> str:
    """The server's page made light and framed: the viewer script loaded from
    :data:`VIEWER_SCRIPT` beside the page, keyframes in single precision, the
    camera of ``view``, the title at the bottom left, the controls folded."""
    source = _viewer_source()
    i = page.find(source)
    start, end = page.rfind("<script>", 0, i), page.find("</script>", i + len(source))
    if i < 0 or start < 0 or end < 0:
        raise RuntimeError("meshcat's static page no longer inlines its viewer script; "
                           "lfdtext.robot.animation does not know this meshcat version")
    page = (page[:start] + f'<script src="{VIEWER_SCRIPT}"></script>'
            + page[end + len("</script>"):])
    page = _BLOB.sub(_single_precision_animation, page)
    extra = [f'<script type="application/json" id="lfd-view">{json.dumps(view)}</script>',
             _CAMERA_JS, f"<script>try {{ viewer.gui.{'open' if show_gui else 'close'}(); }}"
             " catch (e) {}</script>"]
    if title:
        extra.append(
            '<div id="lfd-title" style="position:absolute;bottom:8px;left:10px;'
            'max-width:calc(100% - 32px);font:14px sans-serif;color:#222;'
            'background:rgba(255,255,255,0.8);padding:2px 6px;border-radius:3px;'
            f'pointer-events:none">{html.escape(title)}</div>')
    marker = "</body>"
    i = page.rfind(marker)
    if i < 0:
        return page + "\n".join(extra)
    return page[:i] + "\n".join(extra) + "\n" + page[i:]


_BLOB = re.compile(r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"')

#: Sets the default camera from the page's ``lfd-view`` record (world axes,
#: z up); meshcat's camera and orbit controls work in three.js axes (y up).
_CAMERA_JS = """<script>
(function () {
  var v = JSON.parse(document.getElementById("lfd-view").textContent);
  var t = v.target, c = v.camera;
  viewer.controls.target.set(t[0], t[2], -t[1]);
  viewer.camera.position.set(c[0], c[2], -c[1]);
  viewer.controls.update();
  viewer.set_dirty();
})();
</script>"""


def _single_precision_animation(match: re.Match) -> str:
    """A ``set_animation`` command re-packed with float32 numbers (the others as they are)."""
    data = base64.b64decode(match.group(1))
    command = umsgpack.unpackb(data)
    if command.get("type") != "set_animation":
        return match.group(0)
    packed = umsgpack.packb(command, force_float_precision="single")
    return f'data:application/octet-binary;base64,{base64.b64encode(packed).decode("ascii")}"'


# --------------------------------------------------------------------------
# framing and the shared viewer script
# --------------------------------------------------------------------------
#: Direction from the pad's centre to the default camera, in the pad's frame
#: (writing direction u, up the page v, the pad's normal n): above the page,
#: on the side where lines begin and a little beyond the page's head, so the
#: arm, which reaches the pad from its foot, hides none of the writing (seen
#: from the foot, the writer's view, the forearm covers the page).
PAD_VIEW_DIRECTION = (-0.6, 0.35, 0.72)
#: Camera distance of the default view, in pad diagonals.
PAD_VIEW_DISTANCE = 1.6
#: Camera offset of the default view without a pad (world axes, m).
DEFAULT_CAMERA_OFFSET = (0.35, -0.85, 0.6)
#: File name of the shared viewer script, written beside the pages.
VIEWER_SCRIPT = "meshcat-viewer.js"


def camera_view(pad: Any = None, target: Any = None, camera_offset: Any = None,
                grid_height: float = 0.0) -> dict:
    """The default view of an animation: where the camera looks and stands.

    With a ``pad`` the camera looks at the pad's centre from
    ``PAD_VIEW_DISTANCE`` pad diagonals away along ``PAD_VIEW_DIRECTION``
    (in the pad's frame), so the written characters face the camera. At
    1.6 diagonals (0.58 m for the book's A4 pad) the pad fills about a third
    of a 784 x 520 px frame, the poem's characters (4 cm) span about 20 px,
    and the wrist, the pen and the base stay in view; this was chosen by
    looking at screenshots of the poem's page from six directions and
    distances (the earlier default, 1.1 m from a point halfway between the
    pad and the shoulder, left them at about 8 px).

    Parameters
    ----------
    pad : WritingPad, optional
    target : array_like of shape (3,), optional
        Overrides the looked-at point (default: the pad's centre, without a
        pad (0.25, 0, 0.4)).
    camera_offset : array_like of shape (3,), optional
        Camera position relative to ``target`` in world axes (m); default as
        above, without a pad :data:`DEFAULT_CAMERA_OFFSET`.
    grid_height : float, default 0
        Height (m) of the floor grid: the foot of the robot's base.

    Returns
    -------
    dict
        ``target`` and ``camera`` (lists of 3 floats, world axes, z up) and
        ``grid_height``.
    """
    grid_height = check_float(grid_height, "grid_height")
    if pad is not None:
        centre, R, width, height = _pad_box(pad)
    if target is None:
        target = centre if pad is not None else np.array([0.25, 0.0, 0.4])
    target = check_array(target, "target", ndim=1)
    if target.shape != (3,):
        raise ValueError(f"target must hold 3 numbers, got shape {target.shape}")
    if camera_offset is None and pad is not None:
        direction = R @ np.asarray(PAD_VIEW_DIRECTION, dtype=float)
        camera_offset = (PAD_VIEW_DISTANCE * float(np.hypot(width, height))
                         * direction / np.linalg.norm(direction))
    elif camera_offset is None:
        camera_offset = np.asarray(DEFAULT_CAMERA_OFFSET, dtype=float)
    camera_offset = check_array(camera_offset, "camera_offset", ndim=1)
    if camera_offset.shape != (3,):
        raise ValueError(f"camera_offset must hold 3 numbers, got shape {camera_offset.shape}")
    return {"target": [float(x) for x in target],
            "camera": [float(x) for x in target + camera_offset],
            "grid_height": grid_height}


def _base_height(vmodel: Any, placements: np.ndarray) -> float:
    """Lowest point of the geometry fixed to the world (the robot's base), or 0."""
    low = []
    for g, gobj in enumerate(vmodel.geometryObjects):
        mesh_path = str(getattr(gobj, "meshPath", "") or "")
        if getattr(gobj, "parentJoint", 0) != 0 or Path(mesh_path).suffix.lower() != ".obj":
            continue
        with open(light_mesh(mesh_path), encoding="utf-8") as fh:
            verts = np.array([line.split()[1:4] for line in fh if line.startswith("v ")],
                             dtype=float)
        if verts.size:
            scaled = verts * np.asarray(getattr(gobj, "meshScale", np.ones(3)), dtype=float)
            low.append(float((scaled @ placements[g, :3, :3].T + placements[g, :3, 3])[:, 2].min()))
    return min(low) if low else 0.0


def _viewer_source() -> str:
    return (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text(
        encoding="utf-8")


def write_viewer_script(folder: str | os.PathLike) -> Path:
    """Write meshcat's viewer script (and its licence notes) into ``folder``, once.

    The pages of :func:`animate` load it as ``meshcat-viewer.js`` from their
    own folder. The file is rewritten only when meshcat's script differs (a
    new meshcat version), atomically, so pages being opened never see half a file.

    Returns
    -------
    pathlib.Path
        The script's path.
    """
    folder = Path(folder)
    dist = Path(meshcat.__file__).parent / "viewer" / "dist"
    licence = VIEWER_SCRIPT + ".LICENSE.txt"
    script = _viewer_source().replace("main.min.js.LICENSE.txt", licence, 1).encode("utf-8")
    notes = (dist / "main.min.js.LICENSE.txt").read_bytes()
    for name, content in ((VIEWER_SCRIPT, script), (licence, notes)):
        out = folder / name
        if not (out.is_file() and out.read_bytes() == content):
            atomic_write(out, lambda fh: fh.write(content))   # called before the loop goes on
    return folder / VIEWER_SCRIPT


# --------------------------------------------------------------------------
# showing it in a notebook / book page
# --------------------------------------------------------------------------
def animation_dir() -> Path:
    """Folder whose files the book copies to ``animations/`` at the site root.

    ``book/_extra/animations`` of the repository (``html_extra_path`` in
    ``_config.yml``). A page at ``notebooks/NAME.html`` reaches a file there
    as ``../animations/FILE.html``.
    """
    return Path(__file__).resolve().parents[2] / "book" / "_extra" / "animations"


def embed(path_or_html: str | os.PathLike, height: int = 480, *, src: str | None = None) -> Any:
    """An iframe showing an animation in a notebook or on a book page.

    Parameters
    ----------
    path_or_html : path-like or str
        A file written by :func:`animate`, or an HTML page as a string (shown
        inline through ``srcdoc``). A page of :func:`animate` loads the
        viewer script from its own folder, so show it by its file.
    height : int, default 480
        Height of the frame in pixels (the width is 100 %).
    src : str, optional
        The iframe's address. By default a file inside :func:`animation_dir`
        is addressed as ``../animations/FILE.html`` (relative to the book's
        ``notebooks/`` pages), any other file by its path relative to the
        current directory.

    Returns
    -------
    IPython.display.HTML
    """
    from IPython.display import HTML  # lazy: IPython is there only inside a notebook

    height = check_int(height, "height", minimum=50)
    text = str(path_or_html) if isinstance(path_or_html, str) else None
    style = f'width:100%;height:{height}px;border:1px solid #ddd;border-radius:4px'
    if text is not None and text.lstrip().startswith("<"):
        doc = text.replace("&", "&amp;").replace('"', "&quot;")
        return HTML(f'<div class="lfd-animation"><iframe srcdoc="{doc}" style="{style}">'
                    '</iframe></div>')
    file = Path(path_or_html)
    if not file.is_file():
        raise ValueError(f"path_or_html: no such file {str(file)!r}")
    if src is None:
        try:
            rel = file.resolve().relative_to(animation_dir().resolve())
            src = f"../animations/{rel.as_posix()}"
        except ValueError:
            src = os.path.relpath(file.resolve(), Path.cwd()).replace(os.sep, "/")
    return HTML(f'<div class="lfd-animation"><iframe src="{html.escape(src, quote=True)}" '
                f'style="{style}" title="robot animation" allowfullscreen></iframe></div>')
