"""Cost of long DMP rollouts: time against movement_primitives' DMP, and peak memory.

* A 2-D DMP (30 basis functions) learned from a 1 s stroke is rolled out for
  1, 10 and 60 s at 1 kHz by :meth:`lfdtext.dmp.DMP.rollout` and by
  ``movement_primitives.dmp.DMP.open_loop`` (the same demonstration, 30
  weights per dimension, its integration step equal to the output step of
  1 ms), timed alternately in this process. Target: lfdtext's time <= 1x
  the reference's at every length.
* The peak of the memory allocated during the 60 s rollout (``tracemalloc``,
  the returned arrays included). Target <= 10 MB; the dense convolution
  that the rollout replaced needed two (n - 1, n - 1) matrices, 29 GB each.
* For information: 15 movements at once (15 goals, 10 s at 1 kHz, per
  movement), the 15-sample batch of a PI^BB update through
  :meth:`DMP.rollout_batch` (1 s at 0.01 s, LWR forcing terms), and
  :func:`lfdtext.writing.compound.sequence_dmps` joining 30 pieces of 2 s at
  1 kHz (time, and peak memory with target <= 10 MB).

Usage: ``python benchmarks/bench_dmp_rollout.py``.
"""
from __future__ import annotations

import tracemalloc

import numpy as np
from timing import Figure, best_of, best_of_pair, print_figures

from lfdtext.approximators import LWR
from lfdtext.dmp import DMP
from lfdtext.writing.compound import sequence_dmps

DT = 1e-3
N_BASIS = 30


def _demonstration() -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 1.0, 201)
    s = 10 * t**3 - 15 * t**4 + 6 * t**5
    return t, np.column_stack([s, 0.4 * np.sin(np.pi * s) + 0.1 * np.sin(3 * np.pi * s)])


def _reference(t: np.ndarray, Y: np.ndarray, duration: float):
    from movement_primitives.dmp import DMP as ReferenceDMP

    ref = ReferenceDMP(n_dims=2, execution_time=float(t[-1]), dt=float(t[1] - t[0]),
                       n_weights_per_dim=N_BASIS, int_dt=DT)
    ref.imitate(t, Y)
    ref.configure(start_y=Y[0], goal_y=Y[-1])
    ref.execution_time_ = duration
    ref.dt_ = DT
    return ref


def _peak_mb(fn) -> float:
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def _rollout_figures(t: np.ndarray, Y: np.ndarray) -> list[Figure]:
    dmp = DMP(N_BASIS).fit(t, Y)
    figures = []
    for duration, repeat in ((1.0, 5), (10.0, 3), (60.0, 2)):
        ref = _reference(t, Y, duration)
        _, ours = dmp.rollout(duration=duration, dt=DT)
        _, theirs = ref.open_loop()
        assert ours.shape == theirs.shape == (int(round(duration / DT)) + 1, 2)
        gap = float(np.abs(ours - theirs).max())        # two discretisations of one DMP
        t_ours, t_ref = best_of_pair(lambda: dmp.rollout(duration=duration, dt=DT),
                                     ref.open_loop, repeat)
        figures += [
            Figure(f"rollout {duration:g} s at 1 kHz, lfdtext / movement_primitives",
                   t_ours / t_ref, "<= 1"),
            Figure(f"rollout {duration:g} s at 1 kHz, lfdtext", t_ours * 1e3, None, "ms"),
            Figure(f"rollout {duration:g} s at 1 kHz, movement_primitives", t_ref * 1e3, None,
                   "ms"),
            Figure(f"rollout {duration:g} s, largest gap between the two paths", gap),
        ]
    figures.append(Figure("rollout 60 s at 1 kHz, peak memory (tracemalloc)",
                          _peak_mb(lambda: dmp.rollout(duration=60.0, dt=DT)), "<= 10", "MB"))
    goals = Y[-1] + 0.1 * np.random.default_rng(0).normal(size=(15, 2))
    batch = best_of(lambda: dmp.rollout(goal=goals, duration=10.0, dt=DT), 3)
    figures.append(Figure("15 goals at once, 10 s at 1 kHz, per movement", batch / 15 * 1e3,
                          None, "ms"))
    return figures


def _batch_and_sequence_figures(t: np.ndarray, Y: np.ndarray) -> list[Figure]:
    sel = ("offsets", "slopes")
    fa = DMP(variant="munzer", approximator=LWR(13)).fit(t, Y)
    theta = fa.parameter_vector(sel)
    thetas = theta + 0.1 * np.random.default_rng(1).normal(size=(15, theta.size))
    batch = best_of(lambda: fa.rollout_batch(thetas, sel, duration=1.0, dt=0.01), 20)
    pieces = [DMP(N_BASIS).fit(t, Y * [1.0, (-1.0) ** i]) for i in range(30)]
    W = np.column_stack([np.arange(31.0), np.zeros(31)])

    def sequence():
        return sequence_dmps(pieces, W, np.full(30, 2.0), overlap=0.3, dt=DT)

    return [
        Figure("rollout_batch, 15 samples, 1 s at 0.01 s (PI^BB update)", batch * 1e6, None,
               "us"),
        Figure("sequence_dmps, 30 pieces of 2 s at 1 kHz (time)", best_of(sequence, 3) * 1e3,
               None, "ms"),
        Figure("sequence_dmps, 30 pieces of 2 s at 1 kHz (peak memory)", _peak_mb(sequence),
               "<= 10", "MB"),
    ]


def main() -> list[Figure]:
    t, Y = _demonstration()
    figures = _rollout_figures(t, Y) + _batch_and_sequence_figures(t, Y)
    print_figures(figures)
    return figures


if __name__ == "__main__":
    main()
