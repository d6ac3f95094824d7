"""The chapter module of "Learning from real hands" (lfdtext.experiments.real_hands), at a
tiny scale, against independent references."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial.distance import directed_hausdorff

from lfdtext.experiments import real_hands as rh
from lfdtext.writing.hands import LetterLibrary, letters2d_samples

SEEDS = tuple(range(100, 110))


def _dp_dtw(a, b):
    """Oracle: the symmetric DTW recurrence cell by cell, in plain Python."""
    n, m = len(a), len(b)
    D = [[np.inf] * (m + 1) for _ in range(n + 1)]
    D[0][0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            c = float(np.linalg.norm(a[i - 1] - b[j - 1]))
            D[i][j] = min(D[i - 1][j - 1] + 2 * c, D[i - 1][j] + c, D[i][j - 1] + c)
    return D[n][m] / (n + m)


def _paths(n, m):
    """Every monotone warping path from (0, 0) to (n-1, m-1)."""
    def walk(i, j):
        if (i, j) == (n - 1, m - 1):
            yield [(i, j)]
            return
        for di, dj in ((1, 1), (1, 0), (0, 1)):
            if i + di < n and j + dj < m:
                for rest in walk(i + di, j + dj):
                    yield [(i, j)] + rest
    return list(walk(0, 0))


def _weighted(path, a, b):
    total, prev = 0.0, None
    for i, j in path:
        c = float(np.linalg.norm(a[i] - b[j]))
        total += 2 * c if prev is None or (i - prev[0] == 1 and j - prev[1] == 1) else c
        prev = (i, j)
    return total


def test_dtw_matches_the_plain_recurrence():
    rng = np.random.default_rng(0)
    for n, m in ((1, 1), (3, 5), (7, 4), (9, 9)):
        a, b = rng.normal(size=(n, 2)), rng.normal(size=(m, 2))
        got = rh.dtw_distance(rh.pair_costs(a[None], b[None]))[0]
        assert got == pytest.approx(_dp_dtw(a, b), rel=1e-12)


def test_dtw_is_the_best_path_by_enumeration():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(4, 2)), rng.normal(size=(5, 2))
    best = min(_weighted(p, a, b) for p in _paths(4, 5)) / 9
    assert rh.dtw_distance(rh.pair_costs(a[None], b[None]))[0] == pytest.approx(best)


def test_dtw_of_a_shifted_copy_is_the_shift():
    a = np.column_stack([np.linspace(0, 1, 30), np.zeros(30)])   # parallel segments
    got = rh.dtw_distance(rh.pair_costs(a[None], (a + [0.0, 0.07])[None]))[0]
    assert got == pytest.approx(0.07, rel=1e-9)
    t = np.linspace(0, 1, 30)
    c = np.column_stack([t, np.sin(3 * t)])   # warping may pair closer points, never farther
    assert rh.dtw_distance(rh.pair_costs(c[None], (c + [0.0, 0.07])[None]))[0] <= 0.07


def test_hausdorff_matches_scipy():
    rng = np.random.default_rng(2)
    A, B = rng.normal(size=(3, 12, 2)), rng.normal(size=(3, 17, 2))
    got = rh.hausdorff_distance(rh.pair_costs(A, B))
    want = [max(directed_hausdorff(a, b)[0], directed_hausdorff(b, a)[0]) for a, b in zip(A, B)]
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_warp_onto_averages_along_the_best_path():
    rng = np.random.default_rng(3)
    ref, seq = rng.normal(size=(4, 2)), rng.normal(size=(5, 2))
    best = min(_paths(4, 5), key=lambda p: _weighted(p, ref, seq))
    want = np.zeros((4, 2))
    for i in range(4):
        want[i] = np.mean([seq[j] for k, j in best if k == i], axis=0)
    np.testing.assert_allclose(rh.warp_onto(ref, seq[None])[0], want)


def test_aligned_mean_undoes_a_time_warp():
    t = np.linspace(0, 1, 60)
    curve = lambda s: np.column_stack([np.cos(3 * s), np.sin(2 * s)])   # noqa: E731
    demos = np.array([curve(t), curve(t ** 1.6), curve(np.sqrt(t))])
    mean = rh.aligned_mean(demos, 0)
    assert np.abs(mean - curve(t)).max() < 0.06
    assert np.abs(demos.mean(axis=0) - curve(t)).max() > 0.1   # averaging in time does not


def test_unit_curve_is_in_its_box_and_even():
    pts = np.column_stack([np.linspace(2, 5, 40), np.linspace(1, 2, 40) ** 2])
    c = rh.unit_curve([pts], 25)
    np.testing.assert_allclose(c.min(axis=0), 0.0, atol=1e-12)
    assert c.max() == pytest.approx(1.0)
    steps = np.linalg.norm(np.diff(c, axis=0), axis=1)
    assert steps.std() / steps.mean() < 0.02


def test_split_is_a_partition():
    rng = np.random.default_rng(0)
    for n in (4, 10, 13, 16):
        taught, held = rh.split_demonstrations(n, rng)
        assert len(held) == max(2, round(n / 4))
        assert sorted(np.r_[taught, held]) == list(range(n))
    with pytest.raises(ValueError, match="at least 4"):
        rh.split_demonstrations(3, rng)


def test_design_seeds_are_refused():
    with pytest.raises(ValueError, match="design"):
        rh.held_out_scores((100, 1), letters="IL")


@pytest.fixture(scope="module")
def scores():
    return rh.held_out_scores(SEEDS, letters="IL")


def test_human_spread_against_an_independent_recount(scores):
    sc, _ = scores
    samples = letters2d_samples("IL")
    for k, seed in enumerate(SEEDS[:1]):
        rng = np.random.default_rng(seed)
        for col, c in enumerate("IL"):
            mine = [s for s in samples if s.label == c]
            _, held = rh.split_demonstrations(len(mine), rng)
            curves = [rh.unit_curve(s.traces) for s in mine]
            haus = [100 * max(directed_hausdorff(curves[h], curves[j])[0],
                              directed_hausdorff(curves[j], curves[h])[0])
                    for h in held for j in range(len(mine)) if j != h]
            dtw = [100 * _dp_dtw(curves[h], curves[j])
                   for h in held for j in range(len(mine)) if j != h]
            assert sc.median("human", "hausdorff")[k, col] == pytest.approx(np.median(haus))
            assert sc.median("human")[k, col] == pytest.approx(np.median(dtw))


def test_library_scores_are_its_letters_distance(scores):
    sc, examples = scores
    ex = examples[0]
    want = [max(directed_hausdorff(ex.library, h)[0], directed_hausdorff(h, ex.library)[0])
            for h in ex.held_out]
    assert sc.median("library", "hausdorff")[0, 0] == pytest.approx(100 * np.median(want))
    assert sc.dtw.shape == (len(rh.KINDS), len(SEEDS), 2)
    assert np.all(sc.dtw > 0) and np.all(sc.hausdorff >= sc.dtw)


def test_rows_headline_and_tables(scores):
    sc, examples = scores
    rows = rh.letter_rows(sc, [13, 15])
    assert [r.letter for r in rows] == ["I", "L"]
    assert rows[1].library_dtw == pytest.approx(sc.median("library")[:, 1].mean())
    assert rows[0].within == (rows[0].library_dtw <= rows[0].human_dtw)
    assert 0 <= rows[0].splits_within <= len(SEEDS)
    h = rh.headline(sc)
    assert h.mean_dtw["human"].mean == pytest.approx(sc.median("human").mean())
    assert h.versus_dtw["replay"].n == len(SEEDS)
    with pytest.raises(ValueError, match="kind"):
        sc.median("robot")


def test_letter_characters_fill_the_glyph_box_as_characters_do():
    from lfdtext.robot.workspace import GLYPH_CENTRE
    from lfdtext.writing.hands import LETTER_SIDE, letter_characters

    lib = LetterLibrary().fit(letters2d_samples("HI"))
    gen = letter_characters(lib, "HIH")
    assert [g.char for g in gen] == list("HIH")
    for g in gen:
        pts = np.concatenate(g.strokes)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        assert np.max(hi - lo) == pytest.approx(LETTER_SIDE)        # larger side 830
        np.testing.assert_allclose((lo + hi) / 2, GLYPH_CENTRE)     # centred in the box
        shape = lib.generate(g.char)                                  # same shape, scaled
        ref = np.concatenate(shape)
        ref = (ref - ref.min(axis=0)) / np.max(np.ptp(ref, axis=0))
        np.testing.assert_allclose((pts - lo) / LETTER_SIDE, ref, atol=1e-9)


def test_write_on_pad_keeps_the_limits():
    lib = LetterLibrary().fit(letters2d_samples("HI"))
    w = rh.write_on_pad(lib, "HI")
    assert w.layout.chars == ["H", "I"]
    assert np.all(w.peak_velocity <= w.margin + 1e-6)
    assert np.all(w.peak_acceleration <= w.margin + 1e-6)
    assert w.seconds >= w.planned_seconds - 1e-9
    np.testing.assert_allclose(w.peak_speed, w.peak_velocity * w.limits.velocity)
    with pytest.raises(ValueError, match="not taught"):
        rh.write_on_pad(lib, "HA")


def test_registered():
    from lfdtext.experiments import registry

    assert registry()["real_hands"][1] is rh.run
