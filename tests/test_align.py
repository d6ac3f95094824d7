"""Tests of lfdtext.align: DTW against a brute-force oracle, alignment, filtering."""
import numpy as np
import pytest

from lfdtext.align import dtw_align, dtw_path, lowpass, resample


def _dtw_bruteforce(a, b):
    """Textbook O(nm) recursion with Python loops (independent of the anti-diagonal code)."""
    n, m = len(a), len(b)
    D = np.full((n + 1, m + 1), np.inf)
    D[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            c = np.linalg.norm(np.atleast_1d(a[i - 1] - b[j - 1]))
            D[i, j] = c + min(D[i - 1, j - 1], D[i - 1, j], D[i, j - 1])
    return D[n, m]


@pytest.mark.parametrize("seed", range(5))
def test_cost_matches_bruteforce(seed):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(int(rng.integers(2, 15)), 2))
    b = rng.normal(size=(int(rng.integers(2, 15)), 2))
    path, cost = dtw_path(a, b)
    assert cost == pytest.approx(_dtw_bruteforce(a, b), rel=1e-12)
    # the path's own summed cost equals the returned cost
    assert cost == pytest.approx(np.linalg.norm(a[path[:, 0]] - b[path[:, 1]], axis=1).sum())


def test_path_is_monotone_and_complete():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=30), rng.normal(size=17)
    path, _ = dtw_path(a, b)
    assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (29, 16)
    steps = np.diff(path, axis=0)
    assert np.all(steps >= 0) and np.all(steps.sum(axis=1) >= 1) and np.all(steps <= 1)


def test_identical_sequences_diagonal_zero_cost():
    a = np.sin(np.linspace(0, 3, 40))
    path, cost = dtw_path(a, a)
    assert cost == 0.0
    np.testing.assert_array_equal(path[:, 0], path[:, 1])


def test_align_recovers_a_known_time_warp():
    t = np.linspace(0, 1, 200)
    ref = np.column_stack([np.sin(2 * np.pi * t), np.cos(3 * np.pi * t)])
    warp = t ** 1.6  # the same movement, slow at first then fast
    seq = np.column_stack([np.sin(2 * np.pi * warp), np.cos(3 * np.pi * warp)])
    aligned = dtw_align(ref, [seq, ref])
    assert aligned.shape == (2, 200, 2)
    assert np.abs(aligned[1] - ref).max() == 0.0
    before = np.abs(seq - ref).max()
    after = np.abs(aligned[0] - ref).max()
    assert after < 0.1 * before


def test_window_band():
    a = np.arange(10.0)
    path, _ = dtw_path(a, a, window=0)
    np.testing.assert_array_equal(path[:, 0], path[:, 1])
    with pytest.raises(ValueError, match="window"):
        dtw_path(np.zeros(10), np.zeros(3), window=-1)


def test_bad_inputs():
    with pytest.raises(ValueError, match="columns"):
        dtw_path(np.zeros((4, 2)), np.zeros((4, 3)))
    with pytest.raises(ValueError, match="NaN"):
        dtw_path([0.0, np.nan], [0.0, 1.0])
    with pytest.raises(ValueError, match="row"):
        dtw_path(np.zeros(0), np.zeros(3))
    with pytest.raises(ValueError, match="at least one"):
        dtw_align(np.zeros(4), [])


def test_inputs_not_modified():
    a = np.linspace(0, 1, 9)
    b = a.copy() ** 2
    a0, b0 = a.copy(), b.copy()
    dtw_align(a, [b])
    np.testing.assert_array_equal(a, a0)
    np.testing.assert_array_equal(b, b0)


def test_lowpass_removes_high_frequency_keeps_low():
    dt = 0.01
    t = np.arange(0, 4, dt)
    low = np.sin(2 * np.pi * 0.5 * t)
    high = 0.3 * np.sin(2 * np.pi * 20 * t)
    out = lowpass(low + high, cutoff=3.0, dt=dt)
    inner = slice(50, -50)
    assert np.abs(out[inner] - low[inner]).max() < 0.01
    with pytest.raises(ValueError, match="Nyquist"):
        lowpass(low, cutoff=60.0, dt=dt)
    with pytest.raises(ValueError, match="dt"):
        lowpass(low, cutoff=1.0, dt=0.0)


def test_resample_endpoints_and_linear():
    Y = np.column_stack([np.arange(5.0), 2 * np.arange(5.0)])
    R = resample(Y, 9)
    np.testing.assert_allclose(R[:, 0], np.linspace(0, 4, 9))
    np.testing.assert_allclose(R[:, 1], np.linspace(0, 8, 9))
    assert resample(np.arange(3.0), 5).shape == (5,)


def test_resample_arclength_on_an_l_shape():
    """An L of legs 3 and 1 (length 4), with a repeated corner point: exact positions."""
    from lfdtext.align import arclength, resample_arclength

    P = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 0.0], [3.0, 1.0]])
    np.testing.assert_allclose(arclength(P), [0.0, 3.0, 3.0, 4.0])
    out = resample_arclength(P, 5)
    np.testing.assert_allclose(out, [[0, 0], [1, 0], [2, 0], [3, 0], [3, 1]], atol=1e-12)
    at = resample_arclength(P, progress=[0.0, 0.125, 0.875, 1.0])
    np.testing.assert_allclose(at, [[0, 0], [0.5, 0], [3, 0.5], [3, 1]], atol=1e-12)
    np.testing.assert_array_equal(resample_arclength(np.ones((3, 2)), 4), np.ones((4, 2)))
    with pytest.raises(ValueError, match="n"):
        resample_arclength(P, 1)
    with pytest.raises(ValueError, match="points"):
        resample_arclength([1.0, 2.0], 4)
