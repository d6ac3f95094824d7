"""The writing experiment end to end, at the default scale (what the chapters show)."""
from types import SimpleNamespace

import numpy as np
import pytest

from lfdtext.datasets import POEM_GENERATED, POEM_TAUGHT, load_hanzi
from lfdtext.experiments import registry, run_experiment
from lfdtext.experiments.writing import SETTINGS, run, segmentation_accuracy
from lfdtext.writing import character_distance


#: The default settings with a smaller step 5 and fewer numbers of Gaussians:
#: these tests check how the tables are made, which neither the number of
#: characters drawn, nor the size of the cover (the elements of at least 0.1 %
#: of the strokes: 13 characters added instead of 26, every stroke type of the
#: poem among them), nor the K between the first and the last change; the
#: chapter runs the default settings.
SMALL_DRAW = {"quality_chars": 12, "n_worst": 4, "min_share": 1e-3, "components": (1, 20)}


@pytest.fixture(scope="module")
def result():
    with pytest.MonkeyPatch.context() as mp:
        mp.setitem(SETTINGS, "default", {**SETTINGS["default"], **SMALL_DRAW})
        return run_experiment("writing", scale="default")


def test_registered():
    assert registry()["writing"][1] is run


def _by_sets(found, truth):
    """Signed boundary errors, kept share and extra samples counted sample by sample."""
    out = []
    for (a, b), (ta, tb) in zip(found, truth):
        det, true = set(range(a, b)), set(range(ta, tb))
        early = sum(i < ta for i in det)           # detected before the contact
        missed_start = sum(i < a for i in true)    # pen-down samples lost at the start
        late = sum(i >= tb for i in det)           # detected after the lift
        missed_stop = sum(i >= b for i in true)    # pen-down samples lost at the end
        out.append((missed_start - early, late - missed_stop, len(det & true) / len(true),
                    len(det - true)))
    return np.array(out)


def test_segmentation_errors_by_hand(result):
    """The signed errors and the table recomputed sample by sample from the (start, stop) indices."""
    d = result.data
    found, truth = np.asarray(d.segments), np.asarray(d.session.true_strokes)
    ref = _by_sets(found, truth)
    acc = d.accuracy
    np.testing.assert_array_equal(acc["start_err"], ref[:, 0])
    np.testing.assert_array_equal(acc["stop_err"], ref[:, 1])
    np.testing.assert_allclose(acc["kept"], ref[:, 2])
    np.testing.assert_array_equal(acc["extra"], ref[:, 3])
    ms = 1000.0 / d.session.rate
    for i, row in enumerate(result.tables["segmentation"].rows):
        k = np.flatnonzero(d.session.stroke_char == i)
        assert row[3:7] == pytest.approx([ref[k, 0].min() * ms, ref[k, 0].max() * ms,
                                          ref[k, 1].min() * ms, ref[k, 1].max() * ms])
        assert row[7] == pytest.approx(100.0 * ref[k, 2].min())
    # the distances table is character_distance of the stored characters
    for row, g in zip(result.tables["distances"].rows, d.generated + [d.parts]):
        assert (row[0], row[2]) == (g.char, len(g.strokes))
        assert (row[3], row[4]) == pytest.approx(character_distance(g))


def test_segmentation_accuracy_on_constructed_cuts():
    """Known cuts: one early start, one stroke that stops two samples short, one count mismatch."""
    session = SimpleNamespace(true_strokes=[(10, 30), (50, 70)])
    acc = segmentation_accuracy(session, [(8, 30), (50, 68)])
    assert acc["count_ok"] and (acc["true"], acc["found"]) == (2, 2)
    np.testing.assert_array_equal(acc["start_err"], [-2, 0])
    np.testing.assert_array_equal(acc["stop_err"], [0, -2])
    np.testing.assert_allclose(acc["kept"], [1.0, 0.9])
    np.testing.assert_array_equal(acc["extra"], [2, 0])
    acc = segmentation_accuracy(session, [(8, 30)])
    assert not acc["count_ok"] and "start_err" not in acc
    assert segmentation_accuracy(session, [])["found"] == 0


def test_segmentation_tables(result):
    n_strokes = sum(len(s) for s in load_hanzi(POEM_TAUGHT).values())
    acc = result.data.accuracy
    assert acc["count_ok"] and acc["found"] == SETTINGS["default"]["repeats"] * n_strokes
    rows = result.tables["segmentation"].rows
    assert [r[0] for r in rows] == list(POEM_TAUGHT)
    assert all(r[1] == r[2] for r in rows)
    # the refined cuts (issue: >= 95 % of every stroke's pen-down samples kept); the chapter
    # reads: starts within a few samples before the contact, stops at most one sample after the lift
    ms = 1000.0 / result.data.session.rate
    assert min(r[7] for r in rows) >= 95.0
    assert -5 * ms <= min(r[3] for r in rows) and max(r[4] for r in rows) <= 0.0
    assert min(r[5] for r in rows) >= 0.0 and max(r[6] for r in rows) <= ms
    ok, total = result.data.segmentation_all_correct
    assert total == 20 * SETTINGS["default"]["check_repeats"] and ok == total


def test_components_and_distances(result):
    comp = result.tables["components"].rows
    assert [r[0] for r in comp] == list(SMALL_DRAW["components"])
    # one Gaussian gives a straight line: clearly further from the repeats' mean than 20
    assert comp[0][1] > 10 * comp[-1][1]
    # the generated columns: the second half written with one primitive per stroke
    from lfdtext.writing import compose_character
    K = comp[-1][0]
    d = np.array([character_distance(compose_character(c, result.data.libraries[K], compound=False))
                  for c in POEM_GENERATED])
    assert comp[-1][2:] == pytest.approx([d[:, 0].mean(), d[:, 1].max()])
    rows = result.tables["distances"].rows
    assert [r[0] for r in rows[:10]] == list(POEM_GENERATED) and rows[10][:2] == ["台", "parts"]
    means = np.array([r[3] for r in rows])
    assert np.all(np.isfinite(means)) and np.all(means > 0) and means[:10].mean() < 5.0
    assert result.tables["library"].rows[0] == ["horizontal", max(result.data.library.counts_.values())]
    assert "characters" in result.figures


def test_teaching_and_quality_tables(result):
    """Step 5: the tables recomputed from the stored arrays and, for a few characters, from scratch."""
    import statistics

    from lfdtext.datasets import load_hanzi_medians
    from lfdtext.experiments.writing import BASELINE, LIBRARY_VARIANTS, QUALITY_WRITERS
    from lfdtext.writing import compose_character

    d = result.data
    cfg = d.settings
    assert cfg == {**SETTINGS["default"], **SMALL_DRAW}
    td = d.teaching
    assert len(td.chars) == cfg["quality_chars"] == len(set(td.chars))
    assert [r[0] for r in result.tables["teaching_set"].rows] == list(td.teaching_set.added)
    libs = {"poem": d.library, "extended": td.library}
    rows = {r[0]: r for r in result.tables["quality"].rows}
    assert list(rows) == list(QUALITY_WRITERS) == [q.writer for q in td.quality]
    chapter = ("distances", "teaching_set", "kind_coverage", "quality", "quality_mean", "worst")
    assert all(len(result.tables[k].columns) <= 7 for k in chapter)
    for name in QUALITY_WRITERS:
        m, w = td.mean[name], td.worst[name]
        q = td.quality_of(name)
        assert rows[name][1] == q.mean_median == pytest.approx(statistics.median(m.tolist()))
        assert rows[name][2] == q.worst_median == pytest.approx(statistics.median(w.tolist()))
        assert rows[name][5] == pytest.approx(100.0 * sum(v <= 5.0 for v in w) / len(w))
        assert rows[name][6] == pytest.approx(100.0 * sum(v <= 10.0 for v in w) / len(w))
    with pytest.raises(KeyError, match="no writer"):
        td.quality_of("nobody")
    for name, (which, compound) in LIBRARY_VARIANTS.items():
        m, w = td.mean[name], td.worst[name]
        # three characters written again from the dataset loader's medians
        for i in (0, len(td.chars) // 2, len(td.chars) - 1):
            c = td.chars[i]
            g = compose_character(c, libs[which], load_hanzi_medians(c), compound=compound)
            assert (m[i], w[i]) == pytest.approx(character_distance(g))
        # the worst drawn, worst first, are the largest worst-stroke distances
        worst = [r for r in result.tables["worst"].rows if r[0] == name]
        assert len(worst) == cfg["n_worst"]
        assert [r[3] for r in worst] == pytest.approx(sorted(w.tolist(), reverse=True)[:cfg["n_worst"]])
    cov = {r[0]: r for r in result.tables["kind_coverage"].rows}
    for k, n in d.library.counts_.items():
        assert cov[k][5] == n and cov[k][6] == td.library.counts_[k] > n
    assert sum(r[2] for r in cov.values()) == len(td.teaching_set.elements)
    assert all(r[4] == r[2] for r in cov.values())          # the extended set covers every context
    assert {"quality", "worst"} <= set(result.figures)
    for table in result.tables.values():
        if table.name.startswith("tbl-write-"):
            table.to_markdown()                    # the chapter's tables hold no NaN
    # the baseline from the dataset loader's medians, character by character
    from lfdtext.experiments.writing import skeleton_character
    c = td.chars[0]
    g = skeleton_character(c, load_hanzi_medians(c))
    assert (td.mean[BASELINE][0], td.worst[BASELINE][0]) == pytest.approx(character_distance(g))


def test_corner_skeleton_against_drawn_shapes():
    """Two straight legs meeting at a right angle give the two legs themselves; a circular
    arc (no corner) gives a half sine whose largest offset from the chord is the arc's
    sagitta (an independent formula: r (1 - cos(a / 2)) for an arc of angle a)."""
    from lfdtext.experiments.writing import corner_skeleton

    legs = np.vstack([np.linspace([0.0, 0.0], [400.0, 0.0], 60),
                      np.linspace([400.0, 0.0], [400.0, -400.0], 60)[1:]])
    sk = corner_skeleton(legs)
    corner = np.argmin(np.linalg.norm(sk - [400.0, 0.0], axis=1))
    assert np.linalg.norm(sk[corner] - [400.0, 0.0]) < 1.0
    assert np.abs(sk[:corner + 1, 1]).max() < 1.0 and np.abs(sk[corner:, 0] - 400.0).max() < 1.0
    r, a = 500.0, np.deg2rad(60.0)
    t = np.linspace(-a / 2, a / 2, 80)
    arc = np.column_stack([r * np.sin(t), r * np.cos(t)])[::-1]   # written right to left
    sk = corner_skeleton(arc)
    chord = arc[-1] - arc[0]
    rel = sk - arc[0]
    off = np.abs(chord[0] * rel[:, 1] - chord[1] * rel[:, 0]) / np.linalg.norm(chord)
    assert off.max() == pytest.approx(r * (1 - np.cos(a / 2)), rel=0.02)
    np.testing.assert_allclose(sk[[0, -1]], arc[[0, -1]])
    with pytest.raises(ValueError, match="n must"):
        corner_skeleton(arc, n=1)


def test_run_without_teaching_keeps_the_other_chapters_fast():
    from lfdtext.experiments.writing import compute

    with pytest.raises(TypeError, match="teaching"):
        compute("default", teaching="no")


def test_timed_skeleton_is_minimum_jerk_along_each_piece():
    """A straight median is one piece run by the minimum-jerk law (closed form) in
    sqrt(c / 1024) s; two legs at a right angle: the pen rests on the corner, and the pieces
    last in the ratio of the square roots of their chords."""
    from lfdtext.experiments.writing import timed_skeleton

    line = np.linspace([100.0, 500.0], [900.0, 500.0], 30)
    P = timed_skeleton(line)
    assert len(P) == round(np.sqrt(800.0 / 1024.0) / 0.005) + 1
    t = np.linspace(0.0, 1.0, len(P))
    np.testing.assert_allclose((P[:, 0] - 100.0) / 800.0, 10 * t ** 3 - 15 * t ** 4 + 6 * t ** 5,
                               atol=1e-9)
    np.testing.assert_allclose(P[:, 1], 500.0)
    legs = np.vstack([np.linspace([0.0, 0.0], [400.0, 0.0], 60),
                      np.linspace([400.0, 0.0], [400.0, -225.0], 40)[1:]])
    P = timed_skeleton(legs)
    first, second = round(np.sqrt(400.0 / 1024.0) / 0.005), round(np.sqrt(225.0 / 1024.0) / 0.005)
    assert len(P) == first + second + 1
    np.testing.assert_allclose(P[first], [400.0, 0.0], atol=1.0)
    step = np.linalg.norm(np.diff(P, axis=0), axis=1)
    assert step[first - 1] < 0.01 * step.max() and step[first] < 0.01 * step.max()
    with pytest.raises(ValueError, match="dt"):
        timed_skeleton(line, dt=0.0)


def test_kinematics_tables(result):
    """Step 6: the tables from the stored strokes with Student-t intervals (scipy), the
    per-character means from the rows, and one stroke measured again from scratch."""
    from scipy import stats

    from lfdtext.datasets import load_hanzi_medians
    from lfdtext.experiments.writing import (BASELINE, KINEMATICS_SEED, QUALITY_WRITERS,
                                             timed_skeleton)
    from lfdtext.writing import synthesize_session
    from lfdtext.writing.kinematics import log_dimensionless_jerk, profile_distance, speed_profile

    kin = result.data.teaching.kinematics
    assert kin.chars == POEM_GENERATED and len(kin.chars) >= 10
    n_strokes = sum(len(m) for m in load_hanzi(POEM_GENERATED).values())
    assert len(kin.rows) == len(QUALITY_WRITERS) * n_strokes
    table = {r[0]: r for r in result.tables["kinematics"].rows}
    assert list(table) == list(QUALITY_WRITERS)
    assert len(result.tables["kinematics"].columns) <= 7
    for name in QUALITY_WRITERS:
        for values, (m, lo, hi) in ((kin.profile[name], table[name][1:4]),
                                    (kin.jerk_gap[name], table[name][4:7])):
            half = stats.t.ppf(0.975, len(values) - 1) * stats.sem(values)
            assert (m, lo, hi) == pytest.approx((values.mean(), values.mean() - half,
                                                 values.mean() + half))
        mine = [r for r in kin.rows if r.writer == name and r.char == kin.chars[3]]
        assert kin.profile[name][3] == pytest.approx(np.mean([r.profile for r in mine]))
        assert kin.jerk_gap[name][3] == pytest.approx(
            np.mean([abs(r.jerk - r.demo_jerk) for r in mine]))
    jerk_rows = {r[0]: r for r in result.tables["kinematics_jerk"].rows}
    assert list(jerk_rows) == ["demonstrations", *QUALITY_WRITERS]
    # the baseline's first stroke of the first character, from the loader and a new session
    session = synthesize_session(POEM_GENERATED, robot=False, repeats=kin.repeats,
                                 random_state=KINEMATICS_SEED)
    demos = [session.truth.uv[session.truth.label == k] for k in range(len(session.stroke_char))
             if session.stroke_char[k] == 0 and session.stroke_number[k] == 0]
    assert len(demos) == kin.repeats
    P = timed_skeleton(load_hanzi_medians(POEM_GENERATED[0])[0])
    row = next(r for r in kin.rows if r.writer == BASELINE and r.char == POEM_GENERATED[0]
               and r.stroke == 1)
    assert row.profile == pytest.approx(np.mean([profile_distance(speed_profile(P),
                                                                  speed_profile(D))
                                                 for D in demos]))
    assert row.jerk == pytest.approx(log_dimensionless_jerk(P, smoothing=kin.smoothing))
