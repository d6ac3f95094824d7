"""Speed profile and dimensionless jerk of a stroke against closed forms and quadrature."""
import numpy as np
import pytest
from scipy import integrate, optimize

from lfdtext.writing.kinematics import log_dimensionless_jerk, profile_distance, speed_profile


def _min_jerk(tau):
    """Position, speed and jerk of the minimum-jerk movement of unit amplitude and duration."""
    x = 10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5
    v = 30 * tau ** 2 - 60 * tau ** 3 + 30 * tau ** 4
    j = 60 - 360 * tau + 360 * tau ** 2
    return x, v, j


def _line(n, direction=(3.0, -4.0), size=2.5):
    """A minimum-jerk movement along a straight line, sampled at n equal time steps."""
    x, _, _ = _min_jerk(np.linspace(0.0, 1.0, n))
    return size * x[:, None] * np.asarray(direction) / np.linalg.norm(direction)


@pytest.mark.parametrize("n", [12, 60, 300])
def test_minimum_jerk_gives_720(n):
    """Hogan & Sternad (2009): T^5 / A^2 int x'''^2 dt = 720 for a minimum-jerk movement
    (the integral of (60 - 360 t + 360 t^2)^2 over [0, 1]), whatever its size and direction."""
    assert log_dimensionless_jerk(_line(n), onset=0.0) == pytest.approx(np.log(720.0), abs=2e-3)


def test_trimmed_minimum_jerk_against_quadrature():
    """With the 5 % onset, the movement between the two times the speed is 5 % of its peak:
    the value recomputed by quadrature of the closed-form jerk and speed on that interval."""
    peak = 30 / 16
    t0 = optimize.brentq(lambda t: _min_jerk(t)[1] - 0.05 * peak, 1e-9, 0.5)
    t1 = 1.0 - t0
    squared = integrate.quad(lambda t: _min_jerk(t)[2] ** 2, t0, t1)[0]
    length = _min_jerk(t1)[0] - _min_jerk(t0)[0]
    oracle = np.log((t1 - t0) ** 5 / length ** 2 * squared)
    assert log_dimensionless_jerk(_line(400)) == pytest.approx(oracle, abs=2e-3)


def test_jerk_of_a_curve_against_finite_differences():
    """A curved, unevenly timed movement: the value from 80 samples against a numpy
    finite-difference recount (third differences, Riemann sum) on 40,000 samples."""
    def curve(t):
        s = t ** 2 * (3 - 2 * t)
        return np.column_stack([np.cos(2.0 * s) + 0.3 * s, np.sin(3.0 * s)])

    fine = np.linspace(0.0, 1.0, 40001)
    h = fine[1] - fine[0]
    P = curve(fine)
    jerk = np.diff(P, 3, axis=0) / h ** 3
    squared = np.sum(jerk ** 2) * h
    length = np.sum(np.linalg.norm(np.diff(P, axis=0), axis=1))
    oracle = np.log(1.0 / length ** 2 * squared)
    got = log_dimensionless_jerk(curve(np.linspace(0.0, 1.0, 80)), onset=0.0)
    assert got == pytest.approx(oracle, abs=5e-3)


def test_speed_profile_of_minimum_jerk_is_its_bell():
    """Speed over peak speed of the minimum-jerk movement is 16 t^2 (1 - t)^2."""
    t = np.linspace(0.0, 1.0, 51)
    np.testing.assert_allclose(speed_profile(_line(200), n=51, onset=0.0),
                               16 * t ** 2 * (1 - t) ** 2, atol=1e-6)


def test_profile_distance_against_quadrature():
    """Constant speed against the minimum-jerk bell: the RMS difference is the square root
    of the integral of (1 - 16 t^2 (1 - t)^2)^2 over [0, 1] (by quadrature)."""
    steady = np.linspace([0.0, 0.0], [1.0, 2.0], 100)
    flat = speed_profile(steady, n=2001, onset=0.0)
    np.testing.assert_allclose(flat, 1.0, atol=1e-9)
    bell = speed_profile(_line(200), n=2001, onset=0.0)
    oracle = np.sqrt(integrate.quad(lambda t: (1 - 16 * t ** 2 * (1 - t) ** 2) ** 2, 0, 1)[0])
    assert profile_distance(flat, bell) == pytest.approx(oracle, rel=1e-3)
    assert profile_distance(bell, bell) == 0.0


def test_rests_are_left_out():
    """Rests before and after the movement change neither measure (with the onset), and
    change the jerk without it (a longer T, the same integral)."""
    P = _line(101)
    rested = np.vstack([np.repeat(P[:1], 30, 0), P, np.repeat(P[-1:], 30, 0)])
    assert log_dimensionless_jerk(rested) == pytest.approx(log_dimensionless_jerk(P), abs=0.05)
    np.testing.assert_allclose(speed_profile(rested), speed_profile(P), atol=0.02)
    assert log_dimensionless_jerk(rested, onset=0.0) > log_dimensionless_jerk(P, onset=0.0) + 1.0


def test_smoothing_removes_the_kinks_of_a_polyline():
    """A polyline walked by minimum jerk: unsmoothed, its log jerk grows with the sampling
    rate (the kinks); smoothed over 3 % of the movement, the two rates agree."""
    from lfdtext.align import resample_arclength
    from lfdtext.planar import min_jerk

    zigzag = np.array([[0.0, 0.0], [1.0, 0.3], [2.0, -0.2], [3.0, 0.4], [4.0, 0.0]])
    walk = {n: resample_arclength(zigzag, progress=min_jerk(np.linspace(0, 1, n)))
            for n in (100, 400)}
    raw = [log_dimensionless_jerk(walk[n]) for n in (100, 400)]
    smooth = [log_dimensionless_jerk(walk[n], smoothing=0.03) for n in (100, 400)]
    assert raw[1] - raw[0] > 1.0
    assert abs(smooth[1] - smooth[0]) < 0.2


def test_bad_inputs_are_named():
    with pytest.raises(ValueError, match="points"):
        log_dimensionless_jerk(np.zeros((5, 2)))
    with pytest.raises(ValueError, match="does not move"):
        speed_profile(np.ones((10, 2)))
    with pytest.raises(ValueError, match="onset"):
        speed_profile(_line(20), onset=1.0)
    with pytest.raises(ValueError, match="smoothing"):
        log_dimensionless_jerk(_line(20), smoothing=-0.1)
    with pytest.raises(ValueError, match="n"):
        speed_profile(_line(20), n=1)
    with pytest.raises(ValueError, match="same length"):
        profile_distance(np.ones(5), np.ones(6))
    with pytest.raises(ValueError, match="points"):
        speed_profile(np.full((10, 2), np.nan))
