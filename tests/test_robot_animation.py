"""meshcat animations: the exported page is self-contained, its keyframes are the
robot's Pinocchio placements, the ink follows the pen, no server outlives an
export, and headless Chromium shows the robot moving."""
from __future__ import annotations

import base64
import io
import json
import re
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
import umsgpack   # meshcat's message format (a dependency of meshcat)

from lfdtext.robot import animation, default_pad
from lfdtext.robot.animation import animate, embed, keyframe_indices, meshcat_visualizer

DT = 0.02


def _joint_path(n: int, duration: float) -> np.ndarray:
    """A smooth sweep of every joint from a bent posture (no IK needed)."""
    t = np.linspace(0.0, duration, n)[:, None]
    base = np.array([0.0, 0.7, 0.0, -1.4, 0.0, 0.9, 0.0])
    amp = np.array([0.6, 0.25, 0.3, 0.3, 0.4, 0.3, 0.8])
    return base + amp * np.sin(2 * np.pi * t / duration)


def _points(command: dict) -> np.ndarray:
    """The (m, 3) vertex positions of a set_object command for points."""
    packed = command["object"]["geometries"][0]["data"]["attributes"]["position"]["array"]
    return np.frombuffer(packed.data, dtype=np.float32).reshape(-1, 3).astype(float)


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance of each point to the polyline through ``line``'s rows."""
    if line.shape[0] == 1:
        return np.linalg.norm(points - line[0], axis=1)
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.einsum("pmk,mk->pm", points[:, None, :] - a[None], ab) / np.maximum(
        np.einsum("mk,mk->m", ab, ab), 1e-300)
    foot = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
    return np.min(np.linalg.norm(points[:, None, :] - foot, axis=2), axis=1)


def _commands(page: str) -> list[dict]:
    """Decode every drawing command embedded in a static meshcat page."""
    blobs = re.findall(r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"', page)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


@pytest.fixture(scope="module")
def exported(arm, tmp_path_factory):
    q = _joint_path(151, 3.0)
    out = tmp_path_factory.mktemp("anim") / "sweep.html"
    q_before = q.copy()
    path = animate(arm, q, DT, out, trace=True, title="sweep", repetitions=1)
    np.testing.assert_array_equal(q, q_before)  # input untouched
    page = path.read_text(encoding="utf-8")
    return q, path, page, _commands(page)


# ---------------------------------------------------------------- time base
def test_keyframe_indices_closed_form():
    idx, fps = keyframe_indices(101, 0.01, max_fps=30)
    # step = ceil(100 Hz / 30 Hz) = 4: samples 0, 4, ..., 100 at 25 fps
    np.testing.assert_array_equal(idx, np.arange(0, 101, 4))
    assert fps == pytest.approx(25.0)
    assert idx[-1] / (fps * 4) == pytest.approx(1.0)
    idx, fps = keyframe_indices(10, 0.1)  # 10 Hz < 30 Hz: every sample
    np.testing.assert_array_equal(idx, np.arange(10))
    assert fps == pytest.approx(10.0)
    idx, fps = keyframe_indices(12, 0.01, max_fps=30)  # last sample kept
    np.testing.assert_array_equal(idx, [0, 4, 8, 11])


# ---------------------------------------------------------------- the page
def test_page_is_self_contained(exported):
    _, path, page, commands = exported
    assert path.is_file() and path.stat().st_size > 500_000  # meshes are inside
    urls = re.findall(r"https?://[^\s\"'<>)]+", page)
    fetched = [u for u in urls if not u.startswith(("http://www.w3.org/", "https://www.w3.org/"))]
    # nothing to fetch: every loaded resource is a data URI
    assert not re.search(r"""(src|href)\s*=\s*["']https?:""", page)
    assert not re.search(r"""fetch\(\s*["']https?:""", page)
    assert all(not u.endswith((".js", ".obj", ".stl", ".dae", ".png", ".css")) for u in fetched)
    assert page.count('fetch("data:') == len(commands) > 8
    # the one file it loads is the viewer script beside it, by a relative address
    assert re.findall(r"""\bsrc\s*=\s*["']([^"']+)""", page) == [animation.VIEWER_SCRIPT]
    assert (path.parent / animation.VIEWER_SCRIPT).is_file()
    assert "sweep" in page  # the title


def test_meshes_of_every_link(arm, exported):
    commands = exported[3]
    meshes = [c for c in commands if c["type"] == "set_object" and "/robot/" in c["path"]]
    names = {c["path"].split("/robot/")[1].split("/")[0] for c in meshes}
    expected = {g.name for g in arm.visual_model.geometryObjects}
    assert expected <= names
    kinds = {c["object"]["geometries"][0]["type"] for c in meshes}
    assert "_meshfile" in kinds


def _animation(commands):
    anims = [c for c in commands if c["type"] == "set_animation"]
    assert len(anims) == 1
    return anims[0]


def test_keyframes_are_pinocchio_placements(arm, exported):
    q, _, _, commands = exported
    cmd = _animation(commands)
    assert cmd["options"]["play"] is True and cmd["options"]["repetitions"] == 1
    idx, fps = keyframe_indices(q.shape[0], DT)
    clips = {a["path"]: a["clip"] for a in cmd["animations"]}
    link7 = [p for p in clips if p.endswith("/robot/lbr_iiwa_link_7_0")]
    assert len(link7) == 1
    clip = clips[link7[0]]
    assert clip["fps"] == pytest.approx(fps)
    tracks = {t["name"]: t for t in clip["tracks"]}
    keys = tracks[".position"]["keys"]
    assert len(keys) == idx.size
    times = np.array([k["time"] for k in keys]) / clip["fps"]
    np.testing.assert_allclose(times, idx * DT, atol=1e-12)  # duration kept
    pos = np.array([k["value"] for k in keys])
    expected, rot = arm.forward_kinematics(q[idx], frame="lbr_iiwa_link_7")
    # keyframes are stored in single precision: float32 rounding, 6e-8 at 1 m
    np.testing.assert_allclose(pos, expected, rtol=0, atol=2e-7)
    assert np.abs(pos - expected).max() > 0   # really float32, not the float64 values
    # three.js quaternions are (x, y, z, w); compare rotation matrices
    quat = np.array([k["value"] for k in tracks[".quaternion"]["keys"]])
    from scipy.spatial.transform import Rotation
    np.testing.assert_allclose(Rotation.from_quat(quat).as_matrix(), rot, rtol=0, atol=2e-7)


def test_ink_appears_behind_the_pen(arm, exported):
    q, _, _, commands = exported
    cmd = _animation(commands)
    idx, fps = keyframe_indices(q.shape[0], DT)
    tip, _ = arm.forward_kinematics(q, frame="pen_tip")
    dots = {c["path"].rsplit("/", 1)[0]: _points(c)
            for c in commands if c["type"] == "set_object" and "/ink/" in c["path"]}
    assert len(dots) > 10
    appear = {}
    for a in cmd["animations"]:
        if "/ink/" in a["path"]:
            keys = a["clip"]["tracks"][0]["keys"]
            assert keys[0]["value"] is False and keys[-1]["value"] is True
            # every clip spans the whole animation, so loops stay in phase
            assert keys[-1]["time"] == pytest.approx(idx.size - 1)
            appear[a["path"]] = next(k["time"] for k in keys if k["value"])
    assert set(appear) == set(dots)
    for node, pts in dots.items():
        shown_at = int(round(appear[node]))
        drawn = tip[: idx[shown_at] + 1]
        # on the path already travelled when the piece appears
        assert _distance_to_polyline(pts, drawn).max() < 1e-5
    # and together the pieces cover the whole path, densely
    allpts = np.vstack(list(dots.values()))
    d = np.min(np.linalg.norm(tip[:, None, :] - allpts[None, :, :], axis=2), axis=1)
    assert d.max() < 1e-5


def test_no_ink_when_the_pen_is_lifted(arm, tmp_path):
    pad = default_pad()
    n = 61
    s = np.linspace(0, 1, n)
    uv = np.column_stack([0.08 * (s - 0.5), np.zeros(n)])
    lift = np.where((s > 0.4) & (s < 0.6), 0.03, 0.0)
    targets = pad.to_world(uv, lift=lift)
    from lfdtext.robot import inverse_kinematics
    q = inverse_kinematics(arm, targets, orientations=pad.pen_orientation())
    path = animate(arm, q, DT, tmp_path / "lift.html", pad=pad, extra_lines=[targets])
    commands = _commands(path.read_text(encoding="utf-8"))
    assert any(c["type"] == "set_object" and c["path"].endswith("/pad") for c in commands)
    line = [c for c in commands if c["type"] == "set_object" and c["path"].endswith("/line_0")]
    assert len(line) == 1
    np.testing.assert_allclose(_points(line[0]), targets, atol=1e-6)  # float32
    dots = [_points(c) for c in commands if c["type"] == "set_object" and "/ink/" in c["path"]]
    allpts = np.vstack(dots)
    _, height = pad.to_pad(allpts)
    assert np.all(np.abs(height) < 0.01)  # only on the pad
    along = (allpts - pad.centre) @ pad.u_axis
    # nothing over the lifted middle fifth of the line
    assert not np.any(np.abs(along) < 0.08 * 0.08)
    assert np.any(along > 0.02) and np.any(along < -0.02)


# ---------------------------------------------------------------- weight and framing
ROBOT_DATA = Path(__file__).resolve().parents[1] / "data" / "robots" / "kuka_iiwa"


def _view(page: str) -> dict:
    """The view record the page's camera script reads."""
    found = re.search(r'<script type="application/json" id="lfd-view">(.*?)</script>', page)
    assert found, "no view record in the page"
    return json.loads(found.group(1))


def _obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of an OBJ file (parsed here, independently)."""
    lines = path.read_text(encoding="utf-8").splitlines()
    verts = np.array([ln.split()[1:4] for ln in lines if ln.startswith("v ")], dtype=float)
    faces = np.array([[int(t.split("/")[0]) - 1 for t in ln.split()[1:4]]
                      for ln in lines if ln.startswith("f ")])
    return verts, faces


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(np.einsum("ptk,tk->pt", p[:, None] - a[None], ab)
                / np.maximum(np.einsum("tk,tk->t", ab, ab), 1e-300), 0.0, 1.0)
    return np.linalg.norm(p[:, None] - (a[None] + t[..., None] * ab[None]), axis=2)


def _distance_to_surface(points: np.ndarray, V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Exact distance of each point to a triangle mesh: to the plane where the
    foot falls inside a triangle (barycentric test), else to its nearest edge.

    Only the triangles that can hold the nearest point are measured: a triangle
    lies in the ball of radius ``r`` about its centroid, so it is at least
    ``|p - centroid| - r`` from ``p``, while the nearest centroid bounds the
    distance from above; the points go in blocks of neighbours (sorted by 1-cm
    cells), each block against the triangles that pass the bound for one of its
    points (1 nm of slack for rounding)."""
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    n = np.cross(b - a, c - a)
    keep = np.linalg.norm(n, axis=1) > 1e-14   # degenerate triangles: their edges
    a, b, c, n = a[keep], b[keep], c[keep], n[keep] / np.linalg.norm(n[keep], axis=1,
                                                                       keepdims=True)
    centre = (a + b + c) / 3.0
    radius = np.max([np.linalg.norm(v - centre, axis=1) for v in (a, b, c)], axis=0)
    order = np.lexsort(np.round(points / 0.01).T[::-1])
    out = np.empty(len(points))
    for lo in range(0, len(points), 32):
        block = order[lo:lo + 32]
        p = points[block]
        dc = np.linalg.norm(p[:, None] - centre[None], axis=2)
        near = np.any(dc - radius <= dc.min(axis=1, keepdims=True) + 1e-9, axis=0)
        at, bt, ct, nt = a[near], b[near], c[near], n[near]
        h = np.einsum("ptk,tk->pt", p[:, None] - at[None], nt)
        foot = p[:, None] - h[..., None] * nt[None]
        inside = np.ones(h.shape, dtype=bool)
        for u, v in ((at, bt), (bt, ct), (ct, at)):
            inside &= np.einsum("ptk,tk->pt", np.cross(v - u, foot - u[None]), nt) >= 0
        d = np.minimum.reduce([_segment_distance(p, at, bt), _segment_distance(p, bt, ct),
                               _segment_distance(p, ct, at)])
        out[block] = np.where(inside, np.abs(h), d).min(axis=1)
    return out


@pytest.fixture(scope="module")
def writing(arm, tmp_path_factory):
    """A 40-s, 50-Hz pen path on the book's pad (three lazy figure-8s), as the
    writing chapters animate it (12.5 keyframes per second)."""
    from lfdtext.robot import inverse_kinematics
    from lfdtext.robot.workspace import lazy_figure8

    pad = default_pad()
    n = 2001
    targets = pad.to_world(lazy_figure8(n, n_loops=3))
    q = inverse_kinematics(arm, targets, orientations=pad.pen_orientation())
    out = tmp_path_factory.mktemp("writing") / "pages" / "writing.html"
    path = animate(arm, q, DT, out, pad=pad, title="亭台六七座 八九十枝花", max_fps=12.5)
    return pad, path, path.read_text(encoding="utf-8")


def test_page_weight_budget_and_shared_viewer_script(writing):
    _, path, page = writing
    assert path.stat().st_size <= 1_500_000   # was 3.25 MB for the poem's 63 s
    source = (Path(animation.meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
              ).read_text(encoding="utf-8")
    assert source[1000:3000] not in page      # the viewer script is not inlined ...
    assert page.count(f'<script src="{animation.VIEWER_SCRIPT}"></script>') == 1
    shared = path.parent / animation.VIEWER_SCRIPT   # ... but beside the page, complete
    assert shared.read_text(encoding="utf-8").splitlines()[1:] == source.splitlines()[1:]
    assert (path.parent / (animation.VIEWER_SCRIPT + ".LICENSE.txt")).is_file()


def test_viewer_script_rewritten_only_when_it_differs(tmp_path):
    script = animation.write_viewer_script(tmp_path)
    stamp = script.stat().st_mtime_ns, script.stat().st_ino
    animation.write_viewer_script(tmp_path)
    assert (script.stat().st_mtime_ns, script.stat().st_ino) == stamp   # left alone
    script.write_text("stale", encoding="utf-8")
    animation.write_viewer_script(tmp_path)
    assert script.stat().st_size > 500_000


def test_camera_looks_at_the_pad_from_its_front(writing):
    pad, _, page = writing
    view = _view(page)
    np.testing.assert_allclose(view["target"], pad.centre, atol=1e-12)
    offset = np.asarray(view["camera"]) - pad.centre
    w, h = pad.size
    # distance chosen from the pad's size: 1.6 diagonals of the A4 pad
    assert np.linalg.norm(offset) == pytest.approx(1.6 * np.hypot(w, h))
    cos_normal = offset @ pad.normal / np.linalg.norm(offset)
    assert cos_normal > 0.6          # in front of the writing, well above its plane


def test_floor_grid_at_the_foot_of_the_base(writing, arm):
    page = writing[2]
    base, _ = _obj(ROBOT_DATA / "meshes" / "link_0.obj")   # the original mesh
    placed = [g for g in arm.visual_model.geometryObjects if g.parentJoint == 0]
    assert len(placed) == 1
    foot = base[:, 2].min() + placed[0].placement.translation[2]
    view = _view(page)
    assert view["grid_height"] == pytest.approx(foot, abs=1e-4)   # light mesh: 0.1 mm
    commands = _commands(page)
    grid = [c for c in commands if c["type"] == "set_object" and c["path"].endswith("/floor/grid")]
    assert len(grid) == 1
    np.testing.assert_allclose(_points(grid[0])[:, 2], foot + 0.0005, atol=2e-4)
    hidden = [c for c in commands if c["type"] == "set_property" and c["path"] == "/Grid"]
    assert hidden and hidden[0]["value"] is False   # meshcat's own grid (at the origin)


def test_camera_without_a_pad_and_explicit_offset(arm, tmp_path):
    q = _joint_path(11, 0.2)
    page = animate(arm, q, DT, tmp_path / "a.html", trace=True).read_text(encoding="utf-8")
    view = _view(page)
    tip, _ = arm.forward_kinematics(q, frame="pen_tip")
    expected = 0.5 * (0.5 * (tip.min(0) + tip.max(0)) + np.array([0.0, 0.0, 0.5]))
    np.testing.assert_allclose(view["target"], expected, atol=1e-12)
    np.testing.assert_allclose(np.subtract(view["camera"], view["target"]), [0.35, -0.85, 0.6])
    page = animate(arm, q, DT, tmp_path / "b.html", pad=default_pad(), target=(0.1, 0.2, 0.3),
                   camera_offset=(1.0, 0.0, 0.5)).read_text(encoding="utf-8")
    view = _view(page)
    np.testing.assert_allclose(view["target"], [0.1, 0.2, 0.3])
    np.testing.assert_allclose(view["camera"], [1.1, 0.2, 0.8])


def test_light_meshes_are_close_to_the_originals(arm, exported):
    originals = sorted((ROBOT_DATA / "meshes").glob("link_*.obj"))
    assert len(originals) == 8
    faces_before = faces_after = 0
    for src in originals:
        V, F = _obj(src)
        L, G = _obj(ROBOT_DATA / "meshes_light" / src.name)
        faces_before, faces_after = faces_before + len(F), faces_after + len(G)
        assert len(G) <= 0.35 * len(F)
        # both surfaces stay close to each other (links are 12-20 cm across): the
        # light vertices and triangle centres to the original surface and the
        # original vertices to the light surface, 99 % within 3.5 mm, all within 8 mm
        # (measured: 99 % within 1.3-3.2 mm, the largest 1.6-7.0 mm, on link 7's rim)
        there = _distance_to_surface(np.vstack([L, L[G].mean(axis=1)]), V, F)
        back = _distance_to_surface(V, L, G)
        for d in (there, back):
            assert np.percentile(d, 99) < 3.5e-3 and d.max() < 8e-3, (src.name, d.max())
        np.testing.assert_allclose(L.min(0), V.min(0), atol=1.5e-3)   # the same box
        np.testing.assert_allclose(L.max(0), V.max(0), atol=1.5e-3)
    assert faces_before > 14_000 and faces_after < 5_000
    # and the pages embed the light copies
    meshes = [c for c in exported[3] if c["type"] == "set_object" and "/robot/" in c["path"]]
    embedded = sum(len(c["object"]["geometries"][0]["data"]) for c in meshes
                   if c["object"]["geometries"][0]["type"] == "_meshfile")
    light_bytes = sum((ROBOT_DATA / "meshes_light" / s.name).stat().st_size for s in originals)
    assert embedded == light_bytes


# ---------------------------------------------------------------- servers
def test_server_stopped_after_normal_exit_and_error():
    with meshcat_visualizer() as vis:
        proc = vis.window.server_proc
        assert proc.poll() is None  # running inside the block
    assert proc.poll() is not None
    with pytest.raises(RuntimeError, match="boom"):
        with meshcat_visualizer() as vis:
            proc = vis.window.server_proc
            raise RuntimeError("boom")
    assert proc.poll() is not None


def test_server_stopped_when_export_fails(arm, tmp_path, monkeypatch):
    seen = []
    real = animation.meshcat_visualizer

    def spy():
        cm = real()

        class Wrapper:
            def __enter__(self):
                vis = cm.__enter__()
                seen.append(vis.window.server_proc)
                return vis

            def __exit__(self, *exc):
                return cm.__exit__(*exc)

        return Wrapper()

    monkeypatch.setattr(animation, "meshcat_visualizer", spy)

    class BrokenPad:
        normal = np.array([0.0, 0.0, 1.0])

        def corners(self):
            raise RuntimeError("broken pad")

    with pytest.raises(RuntimeError, match="broken pad"):
        animate(arm, _joint_path(5, 0.1), DT, tmp_path / "x.html", pad=BrokenPad())
    assert len(seen) == 1 and seen[0].poll() is not None
    assert not (tmp_path / "x.html").exists()


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs, exc", [
    (dict(q=np.zeros((5, 6))), ValueError),
    (dict(q=np.zeros((1, 7))), ValueError),
    (dict(q=np.full((5, 7), np.nan)), ValueError),
    (dict(q="abc"), TypeError),
    (dict(dt=0.0), ValueError),
    (dict(dt=-0.1), ValueError),
    (dict(trace_frame="no_such_frame"), ValueError),
    (dict(repetitions=0), ValueError),
    (dict(max_fps=0.0), ValueError),
    (dict(extra_lines=[np.zeros((4, 2))]), ValueError),
    (dict(camera_offset=(1.0, 2.0)), ValueError),
])
def test_bad_input(arm, tmp_path, kwargs, exc):
    args = dict(q=np.zeros((5, 7)), dt=0.1, path=tmp_path / "bad.html")
    args.update(kwargs)
    with pytest.raises(exc):
        animate(arm, args.pop("q"), args.pop("dt"), args.pop("path"), **args)
    assert not (tmp_path / "bad.html").exists()


def test_keyframe_indices_bad_input():
    with pytest.raises(ValueError, match="n_samples"):
        keyframe_indices(1, 0.1)
    with pytest.raises(ValueError, match="dt"):
        keyframe_indices(10, 0.0)
    with pytest.raises(TypeError, match="n_samples"):
        keyframe_indices(2.5, 0.1)


def test_embed(tmp_path, exported, monkeypatch):
    path = exported[1]
    frame = embed(path, height=300)
    assert "<iframe" in frame.data and "height:300px" in frame.data
    # a file in the book's extra folder is addressed from the notebooks/ pages
    adir = tmp_path / "book" / "_extra" / "animations"
    adir.mkdir(parents=True)
    (adir / "a.html").write_text("<html></html>", encoding="utf-8")
    monkeypatch.setattr(animation, "animation_dir", lambda: adir)
    assert 'src="../animations/a.html"' in embed(adir / "a.html").data
    inline = embed("<html><body>x</body></html>")
    assert "srcdoc=" in inline.data
    with pytest.raises(ValueError, match="path_or_html"):
        embed(tmp_path / "missing.html")
    with pytest.raises(ValueError, match="height"):
        embed(path, height=10)


# ---------------------------------------------------------------- browser
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")


@pytest.fixture(scope="module")
def chromium():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    profile = tempfile.mkdtemp(prefix="lfdtext-anim-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage",
                 "--window-size=640,480", f"--user-data-dir={profile}"):
        opts.add_argument(flag)
    driver = webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER), options=opts)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


_LOADED_JS = """
return typeof viewer !== 'undefined' && viewer.animator.actions.length > 0
    && viewer.scene_tree.find(["meshcat", "lfd", "robot"]).object.children.length > 0;
"""


def _open(driver, page: Path) -> None:
    driver.get(page.resolve().as_uri())
    deadline = time.monotonic() + 60
    while not driver.execute_script(_LOADED_JS):
        assert time.monotonic() < deadline, f"{page.name}: the scene did not load"
        time.sleep(0.2)


def _frame_at(driver, seconds: float) -> np.ndarray:
    """A screenshot of the scene at animation time ``seconds`` (paused, seeked)."""
    from PIL import Image

    driver.execute_script(f"viewer.animator.pause(); viewer.animator.seek({seconds});"
                          "viewer.render();")
    png = driver.get_screenshot_as_png()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)


def _orange_fraction(img: np.ndarray) -> float:
    """Share of pixels in the iiwa's orange (links 3 and 6)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return float(np.mean((r > 150) & (g > 40) & (g < 150) & (b < 70) & (r - g > 80)))


@pytest.mark.skipif(CHROMIUM is None or CHROMEDRIVER is None,
                    reason="headless Chromium (with chromedriver) is not installed")
def test_renders_and_moves_in_headless_chromium(exported, chromium):
    path = exported[1]
    _open(chromium, path)   # from file://, the viewer script from the file beside it
    assert chromium.execute_script("return document.querySelector('script[src]').src").endswith(
        "/" + animation.VIEWER_SCRIPT)
    early, late = _frame_at(chromium, 0.3), _frame_at(chromium, 1.8)
    for img in (early, late):
        assert img.std() > 10          # not a blank page
        assert _orange_fraction(img) > 0.002  # the robot is drawn
    changed = np.mean(np.abs(early - late).sum(axis=2) > 40)
    assert changed > 0.005             # and it has moved
    # the orbit controls turn about the recorded target (three.js axes: x, z, -y)
    target = chromium.execute_script("const t = viewer.controls.target; return [t.x, t.y, t.z];")
    view = _view(exported[2])
    np.testing.assert_allclose(target, [view["target"][0], view["target"][2],
                                        -view["target"][1]], atol=1e-9)


@pytest.mark.skipif(CHROMIUM is None or CHROMEDRIVER is None,
                    reason="headless Chromium (with chromedriver) is not installed")
@pytest.mark.parametrize("width", [420, 1400])
def test_controls_do_not_cover_the_title(writing, chromium, width):
    chromium.set_window_size(width, 700)
    try:
        _open(chromium, writing[1])
        rects = chromium.execute_script(
            "const r = e => { const b = e.getBoundingClientRect();"
            " return [b.left, b.top, b.right, b.bottom]; };"
            "return [r(document.getElementById('lfd-title')), r(viewer.gui.domElement),"
            " window.innerWidth, window.innerHeight];")
    finally:
        chromium.set_window_size(640, 480)
    title, gui, inner_w, inner_h = rects
    assert title[2] > title[0] and gui[2] > gui[0]   # both shown
    apart = title[2] <= gui[0] or gui[2] <= title[0] or title[3] <= gui[1] or gui[3] <= title[1]
    assert apart, (title, gui)
    assert 0 <= title[0] and title[2] <= inner_w and title[3] <= inner_h   # inside the frame
