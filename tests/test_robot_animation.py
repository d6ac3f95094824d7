"""meshcat animations: the exported page is self-contained, its keyframes are the
robot's Pinocchio placements, the ink follows the pen, no server outlives an
export, and headless Chromium shows the robot moving."""
from __future__ import annotations

import base64
import re
import shutil
import subprocess
import tempfile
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
    np.testing.assert_allclose(pos, expected, atol=1e-9)
    # three.js quaternions are (x, y, z, w); compare rotation matrices
    quat = np.array([k["value"] for k in tracks[".quaternion"]["keys"]])
    from scipy.spatial.transform import Rotation
    np.testing.assert_allclose(Rotation.from_quat(quat).as_matrix(), rot, atol=1e-9)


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


def _screenshot(page: Path, out: Path, virtual_ms: int) -> np.ndarray:
    from PIL import Image

    profile = tempfile.mkdtemp(prefix="lfdtext-anim-")
    try:
        subprocess.run(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", "--disable-dev-shm-usage", f"--user-data-dir={profile}",
             f"--screenshot={out}", "--window-size=640,480",
             f"--virtual-time-budget={virtual_ms}", page.resolve().as_uri()],
            check=True, capture_output=True, timeout=90)
    finally:
        shutil.rmtree(profile, ignore_errors=True)
    return np.asarray(Image.open(out).convert("RGB"), dtype=float)


def _orange_fraction(img: np.ndarray) -> float:
    """Share of pixels in the iiwa's orange (links 3 and 6)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return float(np.mean((r > 150) & (g > 40) & (g < 150) & (b < 70) & (r - g > 80)))


@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed")
def test_renders_and_moves_in_headless_chromium(exported, tmp_path):
    path = exported[1]
    early = _screenshot(path, tmp_path / "early.png", 300)
    late = _screenshot(path, tmp_path / "late.png", 1800)
    for img in (early, late):
        assert img.std() > 10          # not a blank page
        assert _orange_fraction(img) > 0.002  # the robot is drawn
    changed = np.mean(np.abs(early - late).sum(axis=2) > 40)
    assert changed > 0.005             # and it has moved
