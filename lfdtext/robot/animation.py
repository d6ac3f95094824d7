"""Self-contained meshcat animations of the arm, for the book's pages.

:func:`animate` turns a joint trajectory into a single HTML file: the iiwa's
visual meshes, one animation keyframe per displayed frame, an optional "ink"
trace of the pen tip that appears as the pen moves, the writing pad and any
extra reference lines. Everything (the viewer's JavaScript and the meshes) is
embedded in the file, so it plays offline when opened or when a book page
shows it in an ``<iframe>`` (:func:`embed`).

meshcat builds the scene in a server process; :func:`meshcat_visualizer`
starts one and always stops it again, also when building the scene fails, so
no ``meshcat-server`` outlives a notebook run.
"""
from __future__ import annotations

import contextlib
import html
import io
import os
import warnings
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from lfdtext._extras import require
from lfdtext.validation import check_array, check_float, check_int

pin = require("pinocchio", "robot")   # ImportErrors naming the extra if missing
with warnings.catch_warnings():  # meshcat's server module raises a DeprecationWarning on import
    warnings.simplefilter("ignore", DeprecationWarning)
    meshcat = require("meshcat", "robot")
    import meshcat.animation
    import meshcat.geometry as mg

__all__ = [
    "meshcat_visualizer",
    "shutdown_visualizer",
    "animate",
    "animation_dir",
    "embed",
    "keyframe_indices",
]

#: Colour of the ink trace (dark blue), the pad and the reference lines.
INK_COLOR = 0x1B2A80
PAD_COLOR = 0xF4F1E8
LINE_COLOR = 0xD62728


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


def _geometry(gobj: Any) -> tuple[Any, np.ndarray]:
    """A meshcat geometry for a pinocchio GeometryObject, and its 4x4 local transform."""

    mesh_path = str(getattr(gobj, "meshPath", "") or "")
    local = np.eye(4)
    local[:3, :3] = np.diag(np.asarray(getattr(gobj, "meshScale", np.ones(3)), dtype=float))
    suffix = Path(mesh_path).suffix.lower()
    if suffix == ".obj":
        return mg.ObjMeshGeometry.from_file(mesh_path), local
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
    camera_offset: Sequence[float] = (0.35, -0.85, 0.6),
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
        Point the camera looks at (default: halfway between the middle of the
        traced path and the robot's shoulder).
    camera_offset : sequence of 3 float, default (0.35, -0.85, 0.6)
        Camera position relative to ``target``, in world axes (m).
    show_gui : bool, default False
        Keep meshcat's control panel open (play/pause/time scrubber).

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
    camera_offset = check_array(camera_offset, "camera_offset", ndim=1)
    if camera_offset.shape != (3,):
        raise ValueError(f"camera_offset must hold 3 numbers, got shape {camera_offset.shape}")
    if trace and not model.existFrame(trace_frame):
        raise ValueError(f"trace_frame {trace_frame!r} is not a frame of arm.model")
    lines = [check_array(line, f"extra_lines[{i}]", ndim=2, n_columns=3, min_rows=2)
             for i, line in enumerate(extra_lines or [])]
    path = Path(path)

    idx, fps = keyframe_indices(q.shape[0], dt, max_fps)
    placements = _placements(model, vmodel, q, idx)
    tip, target = _trace_and_target(arm, q, trace or target is None, trace_frame, target)

    anim = meshcat.animation.Animation(default_framerate=fps)
    with meshcat_visualizer() as vis:
        root = vis["lfd"]
        # orbit about the target: shift the scene (and the floor grid) by -target
        shift = np.eye(4)
        shift[:3, 3] = -target
        root.set_transform(shift)
        vis["/Grid"].set_transform(shift)
        vis["/Axes"].set_property("visible", False)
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

        offset = np.asarray(camera_offset, dtype=float)
        # the camera lives in meshcat's y-up frame: world (x, y, z) -> (x, z, -y)
        vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(offset[0]), float(offset[2]), float(-offset[1])])
        vis.set_animation(anim, play=True,
                          repetitions=10**9 if repetitions is None else repetitions)
        page = vis.static_html()

    page = _finish_page(page, title=title, show_gui=show_gui)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page, encoding="utf-8")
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
                      target: Any) -> tuple[np.ndarray | None, np.ndarray]:
    """The path of ``trace_frame`` (if asked for and the frame exists) and the
    checked camera target (default: halfway between the middle of the traced
    path and the robot's shoulder)."""
    tip = None
    if need_tip and arm.model.existFrame(trace_frame):
        tip = np.asarray(arm.forward_kinematics(q, frame=trace_frame)[0], dtype=float)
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
    rgb = np.array([[(INK_COLOR >> 16) & 255, (INK_COLOR >> 8) & 255, INK_COLOR & 255]],
                   dtype=np.float32) / 255
    for k, dots in _ink_pieces(tip + lift, touching, bounds, 0.35 * ink_width):
        node = root["ink"][f"piece_{k:04d}"]
        colours = np.tile(rgb, (dots.shape[0], 1))
        node["dots"].set_object(
            mg.Points(mg.PointsGeometry(dots.T.astype(np.float32), colours.T),
                      mg.PointsMaterial(size=ink_width, color=INK_COLOR)))
        appear = float(chunk[k + 1])
        with anim.at_frame(node, 0) as frame:
            frame.set_property("visible", "boolean", False)
        with anim.at_frame(node, appear) as frame:
            frame.set_property("visible", "boolean", True)
        if appear < last:
            with anim.at_frame(node, last) as frame:
                frame.set_property("visible", "boolean", True)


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


def _finish_page(page: str, *, title: str | None, show_gui: bool) -> str:
    """Add a caption and (unless asked) fold meshcat's control panel away."""
    extra = []
    if not show_gui:
        extra.append("<script>try { viewer.gui.close(); } catch (e) {}</script>")
    if title:
        extra.append(
            '<div style="position:absolute;top:8px;left:10px;font:14px sans-serif;'
            'color:#222;background:rgba(255,255,255,0.75);padding:2px 6px;'
            f'border-radius:3px;pointer-events:none">{html.escape(title)}</div>')
    marker = "</body>"
    i = page.rfind(marker)
    if i < 0:
        return page + "\n".join(extra)
    return page[:i] + "\n".join(extra) + "\n" + page[i:]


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
        inline through ``srcdoc``; avoid for pages of several MB).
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
