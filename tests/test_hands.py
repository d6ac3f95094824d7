"""Letters learned from human samples (lfdtext.writing.hands)."""
from __future__ import annotations

import numpy as np
import pytest

from lfdtext.writing.hands import LetterLibrary, LetterWarning, letters2d_samples, unit_box
from lfdtext.writing.ink import InkSample


@pytest.fixture(scope="module")
def samples():
    return letters2d_samples("CL")


@pytest.fixture(scope="module")
def library(samples):
    return LetterLibrary(random_state=0).fit(samples)


def _unit(tr):
    lo, side = unit_box([tr])
    return (tr[:, :2] - lo) / side


def _plain_mean(samples, label, n=100):
    """Oracle: the samples resampled evenly in length and averaged point by point
    (no mixture), timed by the mean fraction of length covered over time."""
    shapes, progress = [], []
    u = np.linspace(0.0, 1.0, n)
    for s in samples:
        if s.label != label:
            continue
        P = _unit(s.traces[0])
        seg = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))]
        shapes.append(np.column_stack([np.interp(u * seg[-1], seg, P[:, k]) for k in (0, 1)]))
        t = s.traces[0][:, 2]
        progress.append(np.interp(u, (t - t[0]) / (t[-1] - t[0]), seg / seg[-1]))
    mean_shape, p = np.mean(shapes, axis=0), np.mean(progress, axis=0)
    return np.column_stack([np.interp(p, u, mean_shape[:, k]) for k in (0, 1)])


@pytest.mark.parametrize("label", ["C", "L"])
def test_the_learned_letter_is_the_samples_mean(library, samples, label):
    got = library.generate(label)[0]
    oracle = _plain_mean(samples, label)
    # the DMP's rollout of the GMR mean against the plain pointwise mean: within 2 % of the box
    assert np.max(np.linalg.norm(got - oracle, axis=1)) < 0.02
    assert library.primitive(label).n_samples == sum(s.label == label for s in samples)


def test_generate_places_and_sizes_the_letter(library):
    unit = library.generate("C")[0]
    placed = library.generate("C", origin=(2.0, -1.0), size=0.5)[0]
    np.testing.assert_allclose(placed, np.array([2.0, -1.0]) + 0.5 * unit)


def test_write_lays_letters_out_left_to_right(library):
    strokes = library.write("CL C", size=0.1, spacing=0.2)
    assert len(strokes) == 3 and all(len(s) == 1 for s in strokes)
    left = [s[0][:, 0].min() for s in strokes]
    right = [s[0][:, 0].max() for s in strokes]
    assert right[0] < left[1] and right[1] + 0.1 <= left[2] + 1e-9    # the space advances one size


def test_too_few_samples_and_untaught_letters_are_named(library, samples):
    one = [s for s in samples if s.label == "C"][:1] + [s for s in samples if s.label == "L"]
    with pytest.raises(ValueError, match="'C': 1"):
        LetterLibrary().fit(one)
    with pytest.raises(ValueError, match="'Q' was not taught; taught: CL"):
        library.generate("Q")
    with pytest.raises(ValueError, match="'AQ' were not taught"):
        library.write("CLAQ")
    with pytest.raises(ValueError, match="no label"):
        LetterLibrary().fit([InkSample("", samples[0].traces, samples[0].channels)])
    with pytest.raises(ValueError, match="non-empty sequence"):
        LetterLibrary().fit([])


def test_samples_with_another_stroke_count_are_left_out(samples):
    c = [s for s in samples if s.label == "C"]
    split = c[0].traces[0]
    odd = InkSample("C", (split[:100], split[100:]), c[0].channels)
    with pytest.warns(LetterWarning, match="1 of"):
        lib = LetterLibrary(random_state=0).fit(c[1:] + [odd])
    assert len(lib.primitive("C").dmps) == 1 and lib.primitive("C").n_samples == len(c) - 1


def test_save_and_load_give_the_same_letters(library, tmp_path):
    path = library.save(tmp_path / "hand")
    back = LetterLibrary.load(tmp_path / "hand")
    assert path.name == "hand.npz" and sorted(back.letters_) == ["C", "L"]
    for c in "CL":
        np.testing.assert_array_equal(back.generate(c)[0], library.generate(c)[0])
    np.savez(tmp_path / "bad.npz", **{k: v for k, v in np.load(path).items()
                                       if k != "1.width"})
    with pytest.raises(ValueError, match="bad.npz.*1.width"):
        LetterLibrary.load(tmp_path / "bad.npz")
