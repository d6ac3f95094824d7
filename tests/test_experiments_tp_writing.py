"""Strokes and pads as frames (lfdtext.writing.tp_strokes, lfdtext.experiments.tp_writing).

Oracles: closed-form local views of the stroke frames; WritingPad.to_pad for
the pad frame; a stroke that is one fixed curve in its frames, reproduced for
new start and end points against that curve; rigid motion of a pad-frame
reproduction with the pad (equivariance); and the bad inputs.
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from lfdtext.align import resample_arclength
from lfdtext.datasets import POEM_GENERATED, POEM_TAUGHT, load_hanzi_medians
from lfdtext.experiments import registry
from lfdtext.experiments import tp_writing as ex
from lfdtext.robot import WritingPad
from lfdtext.tpgmm import TPGMR
from lfdtext.writing import character_distance
from lfdtext.writing.strokes import classify_stroke
from lfdtext.writing.tp_strokes import (TPStrokeLibrary, compose_character_tp, fit_stroke_model,
                                        pad_frame, stroke_directions, stroke_frames)


def _rot(a):
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


# ------------------------------------------------------------------ frames
def test_stroke_frames_closed_form():
    p0, p1 = np.array([100.0, 700.0]), np.array([400.0, 300.0])
    A, b = stroke_frames(p0, p1)
    assert A.shape == (2, 3, 3) and b.shape == (2, 3)
    # the end point is (1, 0) in the start frame and the start point (-1, 0) in the end frame
    z_end = np.linalg.solve(A[0], np.array([0.3, *p1]) - b[0])
    z_start = np.linalg.solve(A[1], np.array([0.3, *p0]) - b[1])
    np.testing.assert_allclose(z_end, [0.3, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(z_start, [0.3, -1.0, 0.0], atol=1e-12)
    A_n, _ = stroke_frames(p0, p1, "none")
    np.testing.assert_allclose(np.linalg.det(A_n[:, 1:, 1:]), [1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(A[:, 1:, 1:]), [250000.0] * 2, rtol=1e-12)
    # own directions: the start frame's first axis along the given direction
    A_t, _ = stroke_frames(p0, p1, start_direction=[0.0, 2.0], end_direction=[1.0, 0.0])
    np.testing.assert_allclose(A_t[0, 1:, 1], [0.0, 500.0], atol=1e-9)
    np.testing.assert_allclose(A_t[1, 1:, 1], [500.0, 0.0], atol=1e-9)
    # batched
    A2, b2 = stroke_frames(np.stack([p0, p1]), np.stack([p1, p0]))
    assert A2.shape == (2, 2, 3, 3)
    np.testing.assert_allclose(A2[0], A)


def test_stroke_directions_of_an_l():
    P = np.array([[0.0, 0.0], [0.0, -1.0], [0.0, -1.0], [1.0, -1.0]])   # down, pause, right
    d0, d1 = stroke_directions(P, 0.25)
    np.testing.assert_allclose(d0 / np.linalg.norm(d0), [0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(d1 / np.linalg.norm(d1), [1.0, 0.0], atol=1e-12)


def test_pad_frame_local_view_is_to_pad():
    R = WritingPad(tilt=np.deg2rad(18.0)).rotation
    c, s = np.cos(0.4), np.sin(0.4)
    pad = WritingPad(centre=[0.5, 0.1, 0.3], rotation=R @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]))
    A, b = pad_frame(pad)
    X = np.random.default_rng(0).normal(size=(20, 3)) * 0.1 + pad.centre
    z = np.linalg.solve(A, (np.column_stack([np.zeros(20), X]) - b).T).T
    uv, h = pad.to_pad(X)
    np.testing.assert_allclose(z[:, 1:3], uv, atol=1e-12)
    np.testing.assert_allclose(z[:, 3], h, atol=1e-12)


def test_bad_inputs():
    with pytest.raises(ValueError, match="end must differ"):
        stroke_frames([1.0, 2.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="scaling"):
        stroke_frames([0.0, 0.0], [1.0, 0.0], "log")
    with pytest.raises(ValueError, match="start and end"):
        stroke_frames([0.0, 0.0], [[1.0, 0.0]])
    with pytest.raises(ValueError, match="start_direction"):
        stroke_frames([0.0, 0.0], [1.0, 0.0], start_direction=[0.0, 0.0])
    with pytest.raises(ValueError, match="NaN|finite"):
        stroke_frames([np.nan, 0.0], [1.0, 0.0])
    with pytest.raises(TypeError, match="pad"):
        pad_frame(np.eye(3))
    with pytest.raises(ValueError, match="strokes"):
        fit_stroke_model([])
    with pytest.raises(ValueError, match="orientation"):
        fit_stroke_model([np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]])] * 3, orientation="up")
    with pytest.raises(ValueError, match="kinds"):
        TPStrokeLibrary().fit([np.array([[0.0, 0.0], [1.0, 0.0]])], ["loop"])
    with pytest.raises(TypeError, match="library"):
        compose_character_tp("十", object())


# ------------------------------------------------------------------ one fixed curve in the frames
def _curve(t):
    """A stroke in its chord frame: (0, 0) -> (1, 0) with a bulge and an S."""
    return np.column_stack([t + 0.1 * np.sin(2 * np.pi * t), 0.3 * np.sin(np.pi * t)
                            + 0.05 * np.sin(3 * np.pi * t)])


@pytest.mark.parametrize("orientation", ["chord", "tangent"])
def test_fixed_curve_in_the_frames_is_reproduced_for_new_ends(orientation):
    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 1.0, 60)
    c = _curve(t)
    noise = 1e-3
    repeats = []
    for _ in range(12):
        p0 = rng.uniform(0, 500, 2)
        M = rng.uniform(100, 400) * _rot(rng.uniform(-np.pi, np.pi))
        repeats.append(p0 + c @ M.T + noise * np.linalg.norm(M[:, 0]) * rng.standard_normal((60, 2)))
    model = fit_stroke_model(repeats, n_components=10, n_points=60, orientation=orientation,
                             align=False, reg_covar=1e-7, random_state=0)
    assert isinstance(model, TPGMR)
    worst = 0.0
    for _ in range(5):
        p0 = rng.uniform(0, 500, 2)
        M = rng.uniform(100, 400) * _rot(rng.uniform(-np.pi, np.pi))
        truth = p0 + c @ M.T
        if orientation == "chord":
            A, b = stroke_frames(truth[0], truth[-1])
        else:
            d0, d1 = stroke_directions(truth)
            A, b = stroke_frames(truth[0], truth[-1], start_direction=d0, end_direction=d1)
        y = model.predict(t, A, b)
        worst = max(worst, float(np.abs(y - truth).max() / np.linalg.norm(M[:, 0])))
    # the GMR's piecewise-linear fit of the curve and the noise: a few thousandths of the chord
    assert worst < 1e-2


# ------------------------------------------------------------------ the experiment
@pytest.fixture(scope="module")
def result():
    return ex.run("default")


def test_registered():
    assert registry()["tp_writing"][1] is ex.run


def test_bad_scale():
    with pytest.raises(ValueError, match="scale"):
        ex.compute("huge")


def test_tables(result):
    t = result.tables
    assert set(t) == {"stroke_models", "writers", "distances", "distances_max", "frames",
                      "pad_poses", "pad_errors"}
    assert len(t["distances"].rows) == 11                  # 10 characters and the mean
    n_poses = ex.SETTINGS["default"].n_taught + len(ex.NEW_POSES)
    assert len(t["pad_errors"].rows) == len(t["pad_poses"].rows) == n_poses
    assert all(len(table.columns) <= 7 for table in t.values())
    for table in t.values():
        table.to_markdown()                                # no NaN cell anywhere
    assert set(result.figures) == {"strokes", "relevance", "characters", "pads"}


def test_frame_variant_chosen_on_validation_characters(result):
    """The chosen variant is the one with the lowest mean distance on characters that
    are neither of the poem's halves."""
    data = result.data
    assert not set(data.validation_chars) & set(POEM_TAUGHT + POEM_GENERATED)
    assert len(data.validation_chars) == ex.SETTINGS["default"].n_validation
    means = {(v.orientation, v.scaling): v.validation.mean() for v in data.variants}
    assert data.chosen == min(means, key=means.get)
    assert data.tp_library is data.variant(*data.chosen).library


def test_writer_without_directions_ignores_the_target_directions(result):
    """The 'taught turns' writer sees only each median's type and ends: medians bent
    differently between the same ends (same types) give the same strokes, while the
    writer given the target's directions changes its strokes."""
    lib = result.data.tp_library
    medians = load_hanzi_medians("十")
    bent = []
    for m in medians:
        b = resample_arclength(m, 40)
        b[1:-1] += np.array([0.0, 25.0]) * np.sin(np.linspace(0, np.pi, 40))[1:-1, None]
        bent.append(b)
    assert [classify_stroke(m) for m in medians] == [classify_stroke(m) for m in bent]
    g0 = ex.compose_character_tp_ends("十", lib, medians)
    g1 = ex.compose_character_tp_ends("十", lib, bent)
    for a, b in zip(g0.strokes, g1.strokes):
        np.testing.assert_allclose(a, b, atol=1e-9)
    d0 = compose_character_tp("十", lib, medians).strokes
    d1 = compose_character_tp("十", lib, bent).strokes
    assert max(np.abs(a - b).max() for a, b in zip(d0, d1)) > 1.0
    with pytest.raises(TypeError, match="library"):
        ex.compose_character_tp_ends("十", object())


def test_corner_turns_against_a_drawn_right_angle():
    """A right-angled polyline written exactly turns by 90 degrees at its corner; written
    as the straight chord, by 0 (angles from an independent formula: atan2 of the legs)."""
    corner = np.array([[0.0, 0.0], [300.0, 0.0], [300.0, -300.0]])
    path = np.vstack([np.linspace(corner[0], corner[1], 50),
                      np.linspace(corner[1], corner[2], 50)[1:]])
    legs = np.diff(corner, axis=0)
    truth = abs(np.degrees(np.arctan2(legs[1, 1], legs[1, 0])
                           - np.arctan2(legs[0, 1], legs[0, 0])))
    from lfdtext.writing.composition import GeneratedCharacter
    exact = GeneratedCharacter("x", [path], ["h"], [path], "types")
    chord = GeneratedCharacter("x", [np.linspace(path[0], path[-1], 99)], ["h"], [path],
                               "types")
    np.testing.assert_allclose(ex.corner_turns([exact]), [[truth, truth]], atol=1.0)
    turns = ex.corner_turns([chord])
    assert turns.shape == (1, 2) and abs(turns[0, 0] - truth) < 1.0 and turns[0, 1] < 1.0


def test_pad_draws_are_independent(result):
    """Ten teaching draws of the pad experiment with different seeds; draw 0 is the one
    kept whole."""
    draws = result.data.draws
    assert draws.seeds == tuple(range(10))
    key = (ex.PAD_MODELS[1], "moved")
    assert draws.rms[key].shape == (10,) and np.unique(draws.rms[key]).size == 10
    assert draws.rms[key][0] == result.data.pad_errors[key][0]


def test_tp_strokes_close_to_reference(result):
    d = np.array([character_distance(g) for g in result.data.tp])
    one = np.array([character_distance(g) for g in result.data.dmp_single])
    assert d[:, 0].mean() < 0.75 * one[:, 0].mean()
    assert d[:, 0].mean() < 2.0        # % of the box


def test_pad_frame_reproduction_moves_rigidly_with_the_pad(result):
    """Equivariance: moving and turning the pad moves the reproduced path with it (1e-8)."""
    data = result.data
    model = data.pad_models[ex.PAD_MODELS[0]]
    t = data.demos[0, :, 0]
    P1 = data.new_pads["taught 1"]
    y1 = model.predict(t, *(a[None] for a in pad_frame(P1)))
    for name, P2 in data.new_pads.items():
        y2 = model.predict(t, *(a[None] for a in pad_frame(P2)))
        moved = (y1 - P1.centre) @ P1.rotation @ P2.rotation.T + P2.centre
        np.testing.assert_allclose(y2, moved, atol=1e-8, err_msg=name)
    errs = [data.pad_errors[ex.PAD_MODELS[0], n][0] for n in data.new_pads]
    assert np.ptp(errs) < 1e-6 and max(errs) < 2.0          # mm


def test_base_frame_hurts_far_outside(result):
    r = result.data.draws.rms
    far = r[ex.PAD_MODELS[1], "far outside"] - r[ex.PAD_MODELS[0], "far outside"]
    assert np.all(far > 0) and far.mean() > 0.2                  # mm, in every draw
    assert not result.data.inside["far outside"] and result.data.inside["moved"]


def test_library_default_directions_redraw_a_fixed_curve():
    """Repeats that are one curve, resized and turned: the library's stroke for a new chord,
    with the type's mean turns as directions, is that curve on the new chord."""
    rng = np.random.default_rng(2)
    t = np.linspace(0.0, 1.0, 60)
    c = _curve(t)
    S = []
    for _ in range(8):
        M = rng.uniform(100, 300) * _rot(rng.uniform(-np.pi, np.pi))
        S.append(rng.uniform(0, 400, 2) + c @ M.T)
    lib = TPStrokeLibrary(10, n_points=60, random_state=0).fit(S, ["horizontal"] * 8)
    assert lib.get_params()["n_components"] == 10 and lib.counts_ == {"horizontal": 8}
    p0, p1 = np.array([50.0, 80.0]), np.array([350.0, 480.0])
    y = lib.generate("horizontal", p0, p1)
    M = 500.0 * _rot(np.arctan2(400.0, 300.0))
    truth = p0 + c @ M.T
    assert np.abs(y - truth).max() < 1e-2 * 500.0
    kind, _ = lib.model_for("vertical")                   # untaught: the nearest taught type
    assert kind == "horizontal"


def test_parts_map_the_stroke_affinely():
    """台-style reuse with unequal scaling: the TP-GMR stroke for the mapped frames
    (A = diag(1, a) A_j, sheared and scaled, not a similarity) is the source
    reproduction mapped by the same affine map (equivariance for general A, 1e-8)."""
    from lfdtext.datasets import load_hanzi_medians
    from lfdtext.writing.tp_strokes import compose_from_parts_tp

    rng = np.random.default_rng(4)
    t = np.linspace(0.0, 1.0, 60)
    c = _curve(t)
    reps = []
    for _ in range(3):
        M = rng.uniform(200, 260) * _rot(rng.uniform(-0.2, 0.2))
        line = np.column_stack([150 + 3 * np.sin(np.pi * t), 160 - 40 * t])
        reps.append({"X": [rng.uniform(100, 140, 2) + c @ M.T, line]})
    gen = compose_from_parts_tp("十", reps, parts=[("X", (0, 1), (0, 1))], n_components=6,
                                n_points=60, random_state=0)
    src = reps[0]["X"][0]
    both = np.vstack(reps[0]["X"])
    model = fit_stroke_model([r["X"][0] for r in reps], n_components=6, n_points=60,
                             random_state=0)
    d0, d1 = stroke_directions(src)
    A, b = stroke_frames(src[0], src[-1], start_direction=d0, end_direction=d1)
    y_src = model.predict(t, A, b)
    target = np.vstack(load_hanzi_medians("十"))
    s_lo, s_hi = both.min(0), both.max(0)
    t_lo, t_hi = target.min(0), target.max(0)
    a = (t_hi - t_lo) / (s_hi - s_lo)
    assert abs(a[0] / a[1] - 1.0) > 0.5                  # truly unequal scaling
    np.testing.assert_allclose(gen.strokes[0], (y_src - s_lo) * a + t_lo, atol=1e-8)


# ------------------------------------------------------------------ persistence
def _small_tp_library():
    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 1.0, 60)
    c = _curve(t)
    S, kinds = [], []
    for kind, turn in (("horizontal", 0.0), ("vertical", -np.pi / 2)):
        for _ in range(6):
            M = rng.uniform(100, 300) * _rot(turn + rng.uniform(-0.2, 0.2))
            S.append(rng.uniform(0, 400, 2) + c @ M.T)
            kinds.append(kind)
    return TPStrokeLibrary(4, n_points=60, random_state=0).fit(S, kinds)


def test_tp_library_round_trips_through_a_file(tmp_path):
    lib = _small_tp_library()
    before = {k: (m.tpgmm_.weights_.copy(), m.tpgmm_.means_.copy()) for k, m in lib.models_.items()}
    path = tmp_path / "tp.npz"
    lib.save(path, metadata={"note": "two kinds"})
    back = TPStrokeLibrary.load(path)
    assert back.get_params() == lib.get_params()
    assert back.counts_ == lib.counts_ and back.turns_ == lib.turns_
    assert back.metadata_ == {"note": "two kinds"}
    p0, p1 = np.array([50.0, 80.0]), np.array([350.0, 480.0])
    for kind in ("horizontal", "vertical", "point"):   # "point" is untaught: the nearest type
        assert back.model_for(kind)[0] == lib.model_for(kind)[0]
        np.testing.assert_array_equal(back.generate(kind, p0, p1), lib.generate(kind, p0, p1))
    for k, (w, mu) in before.items():                 # saving changed nothing
        np.testing.assert_array_equal(lib.models_[k].tpgmm_.weights_, w)
        np.testing.assert_array_equal(lib.models_[k].tpgmm_.means_, mu)


def test_tp_library_load_refuses_damaged_files(tmp_path):
    from lfdtext.persistence import load_model, save_model

    lib = _small_tp_library()
    good = tmp_path / "tp.npz"
    lib.save(good)
    with pytest.raises(TypeError, match="metadata"):
        lib.save(tmp_path / "x.npz", metadata=["not", "a", "dict"])
    with pytest.raises(ValueError, match="TPStrokeLibrary"):   # another kind of model
        lib.models_["horizontal"].save(tmp_path / "tpgmr.npz")
        TPStrokeLibrary.load(tmp_path / "tpgmr.npz")
    arrays, params = load_model(good, "TPStrokeLibrary")

    def damaged(name, arrays=arrays, params=params):
        p = tmp_path / f"{name}.npz"
        save_model(p, "TPStrokeLibrary", arrays, params)
        return p

    missing = {k: v for k, v in arrays.items() if k != "vertical.tpgmm_means"}
    with pytest.raises(ValueError, match="missing or unexpected"):
        TPStrokeLibrary.load(damaged("missing", arrays=missing))
    with pytest.raises(ValueError, match="stroke kinds"):
        TPStrokeLibrary.load(damaged("kinds", params=dict(params, kinds=["loop"])))
    with pytest.raises(ValueError, match="counts"):
        TPStrokeLibrary.load(damaged("counts", params=dict(
            params, counts={"horizontal": 0, "vertical": 6})))
    with pytest.raises(ValueError, match="turns"):
        TPStrokeLibrary.load(damaged("turns", params=dict(
            params, turns={"horizontal": [0.0], "vertical": [0.0, 1.0]})))
    bad_cov = dict(arrays)
    bad_cov["vertical.tpgmm_covariances"] = -arrays["vertical.tpgmm_covariances"]
    with pytest.raises(ValueError, match="model of 'vertical' is damaged"):
        TPStrokeLibrary.load(damaged("cov", arrays=bad_cov))
    bad_idx = dict(arrays)
    bad_idx["horizontal.in_dims"] = np.array([0, 1, 2])
    with pytest.raises(ValueError, match="in_dims"):
        TPStrokeLibrary.load(damaged("idx", arrays=bad_idx))
    with pytest.raises(ValueError, match="cannot read"):
        TPStrokeLibrary.load(tmp_path / "nothing-here.npz")
