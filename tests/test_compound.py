"""Compound strokes: corners, hooks, DMP sequencing, and compose_character(compound=...)."""
import numpy as np
import pytest

from lfdtext.datasets import POEM_TAUGHT, load_hanzi_medians
from lfdtext.dmp import DMP
from lfdtext.writing import (StrokeLibrary, character_distance, classify_stroke,
                             compose_character, stroke_distance)
from lfdtext.writing.composition import compose_stroke, piece_primitives
from lfdtext.writing.demonstrations import min_jerk
from lfdtext.writing.compound import (HOOK, find_corners, is_hook, sequence_dmps, split_stroke,
                                      turning_angles)


def polyline(*legs, spacing=10.0, start=(0.0, 0.0)):
    """Points every ``spacing`` units along legs given as (length, direction in degrees)."""
    pts = [np.asarray(start, float)]
    for length, deg in legs:
        n = int(round(length / spacing))
        d = np.array([np.cos(np.radians(deg)), np.sin(np.radians(deg))])
        pts.extend(pts[-1] + d * spacing * np.arange(1, n + 1)[:, None])
    return np.vstack(pts)


# ----------------------------------------------------------------------------- corners
def test_l_shape_corner_at_the_known_index():
    P = polyline((400, 0), (400, -90))           # right, then down: corner at point 40
    assert find_corners(P).tolist() == [40]
    noisy = P + np.random.default_rng(0).normal(0.0, 1.5, P.shape)
    assert find_corners(noisy).tolist() == [40]
    # the turn at the corner is a right angle, clockwise (closed form: -90 degrees)
    s, theta = turning_angles(P)
    assert np.isclose(theta[np.argmin(np.abs(s - 400.0))], -90.0, atol=1e-6)


def test_corner_index_is_sampling_independent():
    # the same L sampled unevenly: only the vertex at the corner is reported
    rng = np.random.default_rng(1)
    xs = np.sort(np.concatenate([[0.0, 400.0], rng.uniform(0, 400, 25)]))
    ys = np.sort(rng.uniform(0, 400, 30))
    P = np.vstack([np.column_stack([xs, np.zeros_like(xs)]),
                   np.column_stack([np.full_like(ys, 400.0), -ys])])
    assert find_corners(P).tolist() == [len(xs) - 1]


def test_hooked_stroke_corner_and_hook():
    P = polyline((600, -90), (120, 135))           # 竖钩: down 600, flick up-left 120
    assert find_corners(P).tolist() == [60]
    sp = split_stroke(P)
    assert sp.hook and len(sp.pieces) == 2
    assert np.allclose(sp.pieces[0][-1], P[60]) and np.allclose(sp.pieces[1][0], P[60])
    assert np.isclose(sp.corners[0], 600.0)
    # a 横折 (the second leg as long as the first) is no hook, nor is a short press
    assert not split_stroke(polyline((400, 0), (400, -90))).hook
    assert not is_hook(polyline((40, -150)), polyline((500, -90)))


def test_straight_and_gently_curved_strokes_have_no_corner():
    rng = np.random.default_rng(2)
    line = polyline((700, -30)) + rng.normal(0.0, 1.0, (71, 2))
    assert find_corners(line).size == 0
    assert len(split_stroke(line).pieces) == 1
    # an arc of radius 1000 turning through 30 degrees: curved, but no corner
    a = np.radians(np.linspace(90, 60, 60))
    arc = 1000.0 * np.column_stack([np.cos(a), np.sin(a)])
    assert find_corners(arc).size == 0


def test_entry_dab_is_not_a_piece():
    # a short dab down-right before a long horizontal: one piece
    P = polyline((40, -60), (500, 0))
    assert find_corners(P).size == 1
    assert len(split_stroke(P).pieces) == 1


def test_two_corners_of_a_z():
    P = polyline((300, 0), (300, -135), (300, 0))   # 横 + 撇 + 横: corners at 30 and 60
    assert find_corners(P).tolist() == [30, 60]
    assert [classify_stroke(p) for p in split_stroke(P).pieces] == \
        ["horizontal", "left-falling", "horizontal"]


def test_corner_bad_inputs():
    with pytest.raises(ValueError, match="points"):
        find_corners(np.zeros((1, 2)))
    with pytest.raises(ValueError, match="points"):
        find_corners(np.zeros((5, 2)))              # zero length
    with pytest.raises(ValueError, match="points"):
        find_corners([[0.0, 0.0], [np.nan, 1.0]])
    with pytest.raises(ValueError, match="scale"):
        find_corners(polyline((100, 0)), scale=0.0)
    with pytest.raises(ValueError, match="threshold"):
        find_corners(polyline((100, 0)), threshold=200.0)
    with pytest.raises(ValueError, match="dab"):
        split_stroke(polyline((100, 0)), dab=1.0)
    with pytest.raises(ValueError, match="piece"):
        is_hook(np.zeros((3, 2)), polyline((100, 0)))
    with pytest.raises(ValueError, match="before"):
        is_hook(polyline((100, 0)), [[1.0, 2.0]])


# ----------------------------------------------------------------------------- sequencing
def line_dmp(n=200, duration=1.0, bend=0.0):
    """A DMP fitted to a minimum-jerk movement from (0, 0) to (1, 0), bulging by ``bend``."""
    t = np.linspace(0.0, duration, n)
    s = min_jerk(n)
    Y = np.column_stack([s, bend * np.sin(np.pi * s)])
    return DMP(30, scaling="similarity").fit(t, Y)


@pytest.fixture(scope="module")
def l_path():
    dmps = [line_dmp(), line_dmp(duration=0.8)]
    W = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, -1.0]])
    return dmps, W, sequence_dmps(dmps, W, [1.0, 0.8], overlap=0.3, dt=0.002)


def test_sequenced_velocity_matches_finite_differences(l_path):
    _, _, seq = l_path
    fd = np.gradient(seq.y, seq.t, axis=0)          # oracle: central differences of the positions
    peak = np.linalg.norm(seq.v, axis=1).max()
    assert np.abs(fd - seq.v)[1:-1].max() < 0.02 * peak


def test_sequenced_path_is_continuous_at_the_joins(l_path):
    _, _, seq = l_path
    dt = seq.t[1]
    speed = np.linalg.norm(seq.v, axis=1)
    jumps_y = np.linalg.norm(np.diff(seq.y, axis=0), axis=1)
    assert jumps_y.max() <= 1.01 * speed.max() * dt            # no position jump
    jumps_v = np.linalg.norm(np.diff(seq.v, axis=0), axis=1)
    for k in seq.onsets[1:]:
        window = jumps_v[k - 3:k + 3]
        assert window.max() < 0.01 * speed.max()                # no velocity jump at the join
    # ... and at the ends of the pieces (their DMPs were run on until they settled)
    assert jumps_v.max() < 0.01 * speed.max()


def test_sequenced_path_reaches_the_goal_without_stopping_or_overshooting(l_path):
    dmps, W, seq = l_path
    assert np.linalg.norm(seq.y[-1] - W[-1]) < 1e-3
    speed = np.linalg.norm(seq.v, axis=1)
    # between the two pieces' speed peaks the pen keeps moving
    k0 = np.argmax(speed[:seq.onsets[1]])
    k1 = seq.onsets[1] + np.argmax(speed[seq.onsets[1]:])
    assert speed[k0:k1].min() > 0.2 * min(speed[k0], speed[k1])
    assert np.isclose(seq.join_speeds()[0], speed[k0:k1 + 1].min() / min(speed[k0], speed[k1]))
    # the corner is rounded inside the L, never overshot
    assert seq.y[:, 0].max() <= 1.0 + 1e-3 and seq.y[:, 1].max() <= 1e-3
    # without overlap the pen stops on the corner (what the overlap avoids)
    still = sequence_dmps(dmps, W, [1.0, 0.8], overlap=0.0, dt=0.002)
    sp = np.linalg.norm(still.v, axis=1)
    assert sp[still.onsets[1]] < 0.01 * sp.max() and still.join_speeds()[0] < 0.01
    assert np.linalg.norm(still.y[still.onsets[1]] - W[1]) < 5e-3


def test_sequenced_pieces_are_the_dmp_rollouts(l_path):
    # oracle: without overlap, each piece is DMP.rollout to the same start and goal, up to
    # the ramp that takes out the rollout's residual r at its end (|correction| <= |r|)
    dmps, W, _ = l_path
    seq = sequence_dmps(dmps, W, [1.0, 0.8], overlap=0.0, dt=0.002, settle=0.0)
    for i, d in enumerate(dmps):
        _, Y = d.rollout(start=W[i], goal=W[i + 1], duration=[1.0, 0.8][i], dt=0.002)
        a = seq.onsets[i]
        r = np.linalg.norm(Y[-1] - W[i + 1])
        assert 0 < r < 1e-2
        dev = np.linalg.norm(seq.y[a:a + len(Y)] - Y, axis=1)
        assert dev[0] < 1e-12 and dev.max() <= r + 1e-12 and np.all(np.diff(dev) > -1e-12)
        assert np.allclose(seq.y[a + len(Y) - 1], W[i + 1], atol=1e-12)


def test_sequence_bad_inputs(l_path):
    dmps, W, _ = l_path
    with pytest.raises(ValueError, match="dmps"):
        sequence_dmps([], W, [1.0])
    with pytest.raises(TypeError, match=r"dmps\[1\]"):
        sequence_dmps([dmps[0], "x"], W, [1.0, 1.0])
    with pytest.raises(ValueError, match=r"dmps\[0\] is not fitted"):
        sequence_dmps([DMP(), dmps[0]], W, [1.0, 1.0])
    with pytest.raises(ValueError, match="waypoints"):
        sequence_dmps(dmps, W[:2], [1.0, 1.0])
    with pytest.raises(ValueError, match="durations"):
        sequence_dmps(dmps, W, [1.0])
    with pytest.raises(ValueError, match="durations"):
        sequence_dmps(dmps, W, [1.0, -1.0])
    with pytest.raises(ValueError, match="overlap"):
        sequence_dmps(dmps, W, [1.0, 1.0], overlap=1.0)
    with pytest.raises(ValueError, match="dt"):
        sequence_dmps(dmps, W, [1.0, 1.0], dt=2.0)
    with pytest.raises(ValueError, match=r"durations / dt.*MAX_STEPS = 1e\+08"):
        sequence_dmps(dmps, W, [1e9, 1.0], dt=1e-3)       # refused before any allocation
    with pytest.raises(ValueError, match="MAX_STEPS"):
        sequence_dmps(dmps, W, [1e300, 1e300], dt=1e-3)


def test_many_overlapping_pieces_are_the_superposition_of_the_rollouts():
    # oracle: eq. (eq-compound-join) summed sample by sample over all pieces, each piece
    # DMP.rollout (settle=0) less its residual along the minimum-jerk ramp
    rng = np.random.default_rng(3)
    n_p, dt = 9, 0.004
    dmps = [line_dmp(bend=b) for b in rng.uniform(-0.3, 0.3, n_p)]
    W = np.cumsum(np.vstack([[0.0, 0.0], rng.normal(size=(n_p, 2))]), axis=0)
    T = rng.uniform(0.3, 0.9, n_p)
    seq = sequence_dmps(dmps, W, T, overlap=0.5, dt=dt, settle=0.0)
    N = len(seq.t)
    ref = np.repeat(W[:1], N, axis=0)
    for i, d in enumerate(dmps):
        steps = int(np.rint(T[i] / dt))
        _, Y = d.rollout(start=W[i], goal=W[i + 1], duration=steps * dt, dt=dt)
        u = np.linspace(0.0, 1.0, len(Y))
        Y = Y - (10 * u**3 - 15 * u**4 + 6 * u**5)[:, None] * (Y[-1] - W[i + 1])
        held = np.empty((N, 2))
        a = seq.onsets[i]
        for k in range(N):                     # y_i held at w_i before, w_{i+1} after
            held[k] = W[i] if k < a else (Y[k - a] if k - a < len(Y) else W[i + 1])
        ref += held - W[i]
    np.testing.assert_allclose(seq.y, ref, rtol=0, atol=1e-12)
    assert np.all(np.diff(seq.onsets) > 0) and np.allclose(seq.y[-1], W[-1], atol=1e-12)


def test_a_minute_of_pieces_at_1khz_in_linear_memory():
    import tracemalloc

    dmps = [line_dmp(bend=0.2 * (-1) ** i) for i in range(30)]
    W = np.column_stack([np.arange(31.0), np.zeros(31)])
    tracemalloc.start()
    try:
        seq = sequence_dmps(dmps, W, np.full(30, 2.0), overlap=0.3, dt=1e-3)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert len(seq.t) > 42_000 and np.all(np.isfinite(seq.y))
    assert peak < 10e6, f"peak {peak / 1e6:.1f} MB"        # Y, V and the jumps: 2 MB each
    np.testing.assert_allclose(seq.y[-1], W[-1], atol=1e-12)


# ----------------------------------------------------------------------------- composition
@pytest.fixture(scope="module")
def median_library():
    """A library fitted on the taught characters' medians, timed by a minimum-jerk profile."""
    from lfdtext.align import resample_arclength

    strokes = [resample_arclength(m, progress=min_jerk(60))
               for c in POEM_TAUGHT for m in load_hanzi_medians(c)]
    return StrokeLibrary(5, random_state=0).fit(strokes, durations=[0.6] * len(strokes)), strokes


def test_library_learns_the_taught_hooks(median_library, tmp_path):
    lib, strokes = median_library
    hooked = [s for s in strokes if split_stroke(s).hook]
    assert lib.hook_ is not None and lib.hook_count_ == len(hooked) >= 3
    assert sum(lib.counts_.values()) == len(strokes)       # the nine types are as before
    assert HOOK not in lib.primitives_
    assert lib.primitive_for(HOOK) is lib.hook_
    # the hook primitive runs from (0, 0) to its mean chord, along x
    assert np.allclose(lib.hook_.path[-1], [lib.hook_.chord, 0.0], atol=0.05 * lib.hook_.chord)
    lib.save(tmp_path / "lib.npz")
    back = StrokeLibrary.load(tmp_path / "lib.npz")
    assert back.hook_count_ == lib.hook_count_
    assert np.array_equal(back.hook_.path, lib.hook_.path)


def test_compound_false_is_the_single_primitive_composition(median_library):
    lib, _ = median_library
    for c in "习国写":
        g = compose_character(c, lib, compound=False)
        assert g.pieces is None
        for m, s, k in zip(load_hanzi_medians(c), g.strokes, g.kinds):
            prim = lib.primitive_for(classify_stroke(m))
            assert k == prim.kind
            assert np.array_equal(s, prim.generate(m[0], m[-1]))


def test_compound_strokes_follow_the_medians_better(median_library):
    lib, _ = median_library
    for c in "习国写":
        single = compose_character(c, lib, compound=False)
        comp = compose_character(c, lib)
        assert character_distance(comp)[1] < character_distance(single)[1]
        for m, s in zip(comp.reference, comp.strokes):
            assert np.allclose(s[0], m[0]) and np.linalg.norm(s[-1] - m[-1]) < 1.0
    g = compose_character("习", lib)
    assert g.pieces[0][-1] == HOOK and g.kinds[0] == "+".join(g.pieces[0])
    # a stroke without corners is its context's primitive (bent to the stroke's bend where the
    # two differ) generalised to its ends ...
    from lfdtext.writing.composition import BEND_WARP_MIN
    from lfdtext.writing.strokes import stroke_bend

    single = compose_character("习", lib, compound=False)
    m2 = g.reference[2]
    prim = lib.primitive_for_stroke(m2)
    if abs(stroke_bend(m2) - stroke_bend(prim.path)) >= BEND_WARP_MIN:
        prim = lib.bent_primitive(prim, stroke_bend(m2))
    assert np.array_equal(g.strokes[2], prim.generate(m2[0], m2[-1]))
    # ... and, from a library without context primitives, exactly as without compound strokes
    _, strokes = median_library
    plain = StrokeLibrary(5, random_state=0, min_context_repeats=0).fit(
        strokes, durations=[0.6] * len(strokes))
    g0, single0 = compose_character("习", plain), compose_character("习", plain, compound=False)
    assert np.array_equal(g0.strokes[2], single0.strokes[2]) and g0.kinds[2] == single0.kinds[2]
    assert np.array_equal(single0.strokes[0], single.strokes[0])   # the types' primitives agree
    m, M = stroke_distance(g.strokes[0], g.reference[0])
    assert M < stroke_distance(single.strokes[0], single.reference[0])[1]


def test_compose_bad_inputs(median_library):
    lib, _ = median_library
    with pytest.raises(TypeError, match="compound"):
        compose_character("习", lib, compound="yes")
    with pytest.raises(ValueError, match="overlap"):
        compose_character("习", lib, overlap=-0.1)
    with pytest.raises(TypeError, match="pieces"):
        piece_primitives([np.zeros((3, 2))], lib)
    with pytest.raises(ValueError, match="median"):
        compose_stroke([[1.0, 2.0]], lib)


# ----------------------------------------------------------------------------- contexts (bend)
def arc(phi_deg, chord=400.0, n=80, sign=1.0):
    """Circular arc from (0, 0) to (chord, 0) through 2 phi, bulging to the left if sign > 0."""
    phi = np.radians(phi_deg)
    R = chord / (2.0 * np.sin(phi))
    t = np.linspace(-phi, phi, n)
    return np.column_stack([chord / 2.0 + R * np.sin(t), sign * (R * np.cos(t) - R * np.cos(phi))])


def test_stroke_bend_closed_forms():
    from lfdtext.writing.strokes import stroke_bend

    assert stroke_bend(polyline((400, 30))) == pytest.approx(0.0, abs=1e-12)
    # a circular arc through 2 phi bulges tan(phi / 2) / 2 chords from its chord
    for phi in (20.0, 60.0, 90.0):
        expected = np.tan(np.radians(phi) / 2.0) / 2.0
        assert stroke_bend(arc(phi, n=401)) == pytest.approx(expected, rel=1e-4)
        assert stroke_bend(arc(phi, n=401, sign=-1.0)) == pytest.approx(-expected, rel=1e-4)
    # written backwards, the bulge is on the other side; turned and scaled, unchanged
    A = arc(60.0, n=401)
    assert stroke_bend(A[::-1]) == pytest.approx(-stroke_bend(A))
    c, s = np.cos(1.0), np.sin(1.0)
    assert stroke_bend(3.0 * A @ np.array([[c, -s], [s, c]]).T + 7.0) == pytest.approx(
        stroke_bend(A))
    with pytest.raises(ValueError, match="start and end"):
        stroke_bend([[0.0, 0.0], [1.0, 1.0], [0.0, 0.0]])


def test_bend_bin_counts_the_edges_below():
    from lfdtext.writing.strokes import BEND_EDGES, bend_bin

    for phi in np.linspace(1.0, 120.0, 37):
        for sign in (1.0, -1.0):
            b = sign * np.tan(np.radians(phi) / 2.0) / 2.0
            P = arc(phi, n=401, sign=sign)
            # brute force on the closed-form bend: the number of edges at or below it
            # (an arc's sampled bend is within 1e-4 of the closed form; skip near-edge cases)
            if min(abs(b - e) for e in BEND_EDGES) > 1e-3:
                assert bend_bin(P) == sum(e <= b for e in BEND_EDGES)


@pytest.fixture(scope="module")
def context_library():
    """Six straight and six bent (bend 0.2) strokes, all taught as horizontal."""
    rng = np.random.default_rng(3)
    straight = [polyline((400 + 20 * k, rng.uniform(-5, 5)), spacing=8.0) for k in range(6)]
    bent = [arc(2.0 * np.degrees(np.arctan(0.4)), chord=380 + 20 * k, n=60)
            + rng.normal(0.0, 0.5, (60, 2)) for k in range(6)]
    strokes = straight + bent
    kinds = ["horizontal"] * len(strokes)
    lib = StrokeLibrary(3, random_state=0, min_context_repeats=4).fit(strokes, kinds)
    return lib, straight, bent, kinds


def test_context_primitives_learn_the_bend(context_library):
    from lfdtext.writing.strokes import bend_bin, stroke_bend

    lib, straight, bent, _ = context_library
    b0, b1 = bend_bin(straight[0]), bend_bin(bent[0])
    assert b0 != b1
    assert lib.context_counts_ == {("horizontal", b0): 6, ("horizontal", b1): 6}
    # the bent context's primitive bends as its repeats do (0.2 chords, closed form)
    assert stroke_bend(lib.contexts_[("horizontal", b1)].path) == pytest.approx(0.2, abs=0.02)
    assert abs(stroke_bend(lib.contexts_[("horizontal", b0)].path)) < 0.02
    # the type's one primitive averages the two shapes: it bends about half as much
    assert 0.05 < stroke_bend(lib.primitive_for("horizontal").path) < 0.15
    # a new bent target is written by the bent context, and comes closer than by the type
    target = arc(2.0 * np.degrees(np.arctan(0.4)), chord=300.0, n=50) + [100.0, 200.0]
    assert lib.primitive_for_stroke(target) is lib.contexts_[("horizontal", b1)]
    by_context = stroke_distance(lib.primitive_for_stroke(target).generate(target[0], target[-1]),
                                 target)[1]
    by_type = stroke_distance(lib.primitive_for("horizontal").generate(target[0], target[-1]),
                              target)[1]
    assert by_context < 0.5 * by_type
    # a bin never taught falls back to the nearest taught bin on the way to the straight one:
    # bent the other way, the straight context; bent further the same way, the bent context;
    # bent a little, the straight context
    straight, bent_ctx = lib.contexts_[("horizontal", b0)], lib.contexts_[("horizontal", b1)]
    assert lib.primitive_for_stroke(arc(60.0, sign=-1.0), "horizontal") is straight
    assert bend_bin(arc(120.0)) > b1 and lib.primitive_for_stroke(arc(120.0), "horizontal") is bent_ctx
    assert b0 < bend_bin(arc(10.0)) < b1
    assert lib.primitive_for_stroke(arc(10.0), "horizontal") is straight
    # a type without contexts falls back to the type's primitive (and its fallbacks); so does the hook
    assert lib.primitive_for_stroke(target, "vertical") is lib.primitive_for("vertical")
    assert lib.primitive_for_stroke(target, HOOK) is lib.primitive_for(HOOK)


def test_context_primitives_leave_the_type_primitives_unchanged(context_library):
    lib, straight, bent, kinds = context_library
    none = StrokeLibrary(3, random_state=0, min_context_repeats=0).fit(straight + bent, kinds)
    rare = StrokeLibrary(3, random_state=0, min_context_repeats=7).fit(straight + bent, kinds)
    assert none.contexts_ == {} and rare.contexts_ == {}
    for other in (none, rare):
        assert np.array_equal(other.primitive_for("horizontal").path,
                              lib.primitive_for("horizontal").path)
    assert none.primitive_for_stroke(bent[0]) is none.primitive_for("horizontal")
    with pytest.raises(ValueError, match="min_context_repeats"):
        StrokeLibrary(3, min_context_repeats=-1).fit(straight, kinds[:6])


def test_context_primitives_survive_save_and_load(context_library, tmp_path):
    import zipfile

    lib, _, bent, _ = context_library
    lib.save(tmp_path / "lib.npz")
    back = StrokeLibrary.load(tmp_path / "lib.npz")
    assert back.context_counts_ == lib.context_counts_
    for key, prim in lib.contexts_.items():
        assert back.contexts_[key].kind == prim.kind
        assert np.array_equal(back.contexts_[key].path, prim.path)
    assert np.array_equal(back.primitive_for_stroke(bent[1]).generate([0, 0], [300, 40]),
                          lib.primitive_for_stroke(bent[1]).generate([0, 0], [300, 40]))
    # the context arrays are stored under names of their own; a file missing one is refused
    with zipfile.ZipFile(tmp_path / "lib.npz") as z:
        names = z.namelist()
        drop = next(n for n in names if "@" in n)
        with zipfile.ZipFile(tmp_path / "cut.npz", "w") as out:
            for n in names:
                if n != drop:
                    out.writestr(n, z.read(n))
    with pytest.raises(ValueError, match="missing"):
        StrokeLibrary.load(tmp_path / "cut.npz")


def test_rounded_turn_is_cut_at_its_apex():
    from lfdtext.writing.composition import split_for_writing

    m = load_hanzi_medians("但")[5]            # a 横折 (classified) in which no corner is found
    assert len(split_stroke(m).pieces) == 1 and classify_stroke(m) == "cross-folding"
    sp = split_for_writing(m)
    assert len(sp.pieces) == 2 and not sp.hook
    # brute force: the vertex farthest from the chord line
    a, b = m[0], m[-1]
    dist = [abs((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])) for p in m]
    apex = m[int(np.argmax(dist))]
    assert np.array_equal(sp.pieces[0][-1], apex) and np.array_equal(sp.pieces[1][0], apex)
    assert np.array_equal(sp.pieces[0][0], m[0]) and np.array_equal(sp.pieces[1][-1], m[-1])
    # a straight stroke and a stroke with corners are cut as split_stroke cuts them
    for P in (polyline((400, 0)), polyline((400, 0), (400, -90))):
        assert [p.tolist() for p in split_for_writing(P).pieces] == [
            p.tolist() for p in split_stroke(P).pieces]


def test_strokes_are_written_by_primitives_bent_to_their_bend(context_library):
    from lfdtext.writing.strokes import bend_bin, stroke_bend

    lib, straight, _, _ = context_library
    b0 = bend_bin(straight[0])
    flat = lib.contexts_[("horizontal", b0)]
    # a sine bump of height (b - b_flat) chords on a near-straight path: its bend is b (closed form)
    for b in (-0.27, -0.1, 0.35):
        bent = lib.bent_primitive(flat, b)
        assert bent.kind == flat.kind and bent.chord == flat.chord
        assert stroke_bend(bent.path) == pytest.approx(b, abs=0.01)
        assert np.allclose(bent.path[[0, -1]], flat.path[[0, -1]])
        # its DMP rolls out the bent path (Hausdorff under 1 % of the chord)
        roll = bent.generate(bent.path[0], bent.path[-1])
        assert stroke_distance(roll, bent.path, box=flat.chord)[1] < 1.0
    assert lib.bent_primitive(flat, stroke_bend(flat.path)).path == pytest.approx(flat.path)
    # an arc bent the other way from every taught context (bend -0.29): the fallback is the
    # straight context, which compose_stroke bends; it comes much closer than the straight one
    target = arc(60.0, chord=350.0, n=80, sign=-1.0) + [50.0, 300.0]
    assert classify_stroke(target) == "horizontal"
    assert lib.primitive_for_stroke(target) is flat
    by_flat = stroke_distance(flat.generate(target[0], target[-1]), target)[1]
    by_bent = stroke_distance(compose_stroke(target, lib)[0], target)[1]
    assert by_bent < 0.3 * by_flat
    # a taught bin spans a range of bends: its primitive (bend about 0.2) is bent to a target's
    # 0.245 in the same bin, and comes closer; a target within BEND_WARP_MIN is written unbent
    from lfdtext.writing.composition import BEND_WARP_MIN

    curved = lib.contexts_[("horizontal", bend_bin(context_library[2][0]))]
    for phi, bent_expected in ((2.0 * np.degrees(np.arctan(0.49)), True),
                               (2.0 * np.degrees(np.arctan(0.41)), False)):
        target = arc(phi, chord=320.0, n=80) + [100.0, 200.0]
        assert lib.primitive_for_stroke(target) is curved
        assert (abs(stroke_bend(target) - stroke_bend(curved.path)) >= BEND_WARP_MIN) == bent_expected
        plain = curved.generate(target[0], target[-1])
        written = compose_stroke(target, lib)[0]
        if bent_expected:
            assert stroke_bend(written) == pytest.approx(stroke_bend(target), abs=0.01)
            assert stroke_distance(written, target)[1] < 0.5 * stroke_distance(plain, target)[1]
        else:
            assert np.array_equal(written, plain)
    with pytest.raises(TypeError, match="prim"):
        lib.bent_primitive("horizontal", 0.1)
    with pytest.raises(ValueError, match="bend"):
        lib.bent_primitive(flat, np.nan)
    with pytest.raises(TypeError, match="bend"):
        lib.bent_primitive(flat, "0.1")


def test_bent_straight_primitive_is_the_half_sine(context_library):
    """On a straight, evenly sampled path the warp is the whole shape: b c sin(pi x / c) (closed form)."""
    from dataclasses import replace

    from lfdtext.writing.strokes import stroke_bend

    lib, _, _, _ = context_library
    flat = lib.primitive_for("horizontal")
    c, n = 300.0, 101
    x = np.linspace(0.0, c, n)
    line = replace(flat, t=np.linspace(0.0, 1.0, n), path=np.column_stack([x, np.zeros(n)]),
                   chord=c)
    keep = {k: np.array(getattr(line, k), copy=True) for k in ("t", "path", "repeats")}
    for b in (0.2, -0.35):
        bent = lib.bent_primitive(line, b)
        assert np.allclose(bent.path[:, 0], x, atol=1e-9)
        assert np.allclose(bent.path[:, 1], b * c * np.sin(np.pi * x / c), atol=1e-9)
        assert stroke_bend(bent.path) == pytest.approx(b, abs=1e-12)
        # a new primitive: nothing of the old one is changed or shared
        for k, v in keep.items():
            assert np.array_equal(getattr(line, k), v)
            assert not np.shares_memory(getattr(bent, k), getattr(line, k))
        # turned and written along a new chord, the DMP keeps the bend (to 1 % of the chord)
        roll = bent.generate(np.array([100.0, 50.0]), np.array([100.0, 50.0 + 2 * c]))
        assert stroke_bend(roll) == pytest.approx(b, abs=0.01)
    closed = replace(line, path=np.vstack([line.path[:-1], line.path[:1]]))
    with pytest.raises(ValueError, match="distinct start and end"):
        lib.bent_primitive(closed, 0.1)
