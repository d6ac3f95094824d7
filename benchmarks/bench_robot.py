"""Speed of the robot layer, against references timed in the same run.

* Inverse-dynamics data-set generation (excitation trajectories, RNEA,
  friction, noise) against a bare Python loop calling ``pinocchio.rnea`` on the
  same states. Ratio = our samples/s over the loop's samples/s (>= 1 means the
  whole generator costs no more than the bare RNEA loop).
* ``Arm.inverse_dynamics`` alone against the same loop.
* ``mj_inverse`` (MuJoCo, via ``MujocoArm.inverse``) against the same loop.
* Inverse kinematics along a lazy figure-8 on the pad (points/s), also
  expressed in bare forward-kinematics calls per IK point.

Target: the data-set generator is at least as fast as the bare RNEA loop
(ratio >= 1); the other figures are for information. ``run_all.py`` runs
this file in the default environment and with one BLAS thread.

Usage: ``python benchmarks/bench_robot.py``.
"""
from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
from timing import Figure, best_of, print_figures  # noqa: E402
import pinocchio as pin  # noqa: E402

from lfdtext.robot import (  # noqa: E402
    MujocoArm,
    default_pad,
    iiwa,
    inverse_dynamics_dataset,
    inverse_kinematics,
    lazy_figure8,
)


def _bare_rnea_loop(model, data, q, v, a) -> np.ndarray:
    out = np.empty_like(q)
    for i in range(q.shape[0]):
        out[i] = pin.rnea(model, data, q[i], v[i], a[i])
    return out


def main(n_samples: int = 50_000, n_ik: int = 1000, repeat: int = 5) -> list[Figure]:
    arm = iiwa()
    X, _ = inverse_dynamics_dataset(arm, n_samples, random_state=0)
    q, v, a = (np.ascontiguousarray(X[:, k * 7:(k + 1) * 7]) for k in range(3))
    data = arm.model.createData()

    # interleaved repeats, best of each: the machine may be shared
    t_bare = t_gen = t_id = np.inf
    for _ in range(repeat):
        t_bare = min(t_bare, best_of(lambda: _bare_rnea_loop(arm.model, data, q, v, a), 1))
        t_gen = min(t_gen, best_of(lambda: inverse_dynamics_dataset(arm, n_samples,
                                                                  random_state=1), 1))
        t_id = min(t_id, best_of(lambda: arm.inverse_dynamics(q, v, a), 1))
    sim = MujocoArm(arm, coulomb=False)
    n_mj = min(n_samples, 10_000)
    t_mj = best_of(lambda: sim.inverse(q[:n_mj], v[:n_mj], a[:n_mj]))
    t_bare_mj = t_bare * n_mj / n_samples

    pad = default_pad()
    path = pad.to_world(lazy_figure8(n_ik, width=0.2, height=0.1))
    t_ik_pos = best_of(lambda: inverse_kinematics(arm, path), repeat=2)
    t_ik_axis = best_of(lambda: inverse_kinematics(arm, path, axes=pad.pen_axis), repeat=2)
    qs = inverse_kinematics(arm, path)
    fid = arm.frame_id(arm.tool_frame)

    def fk_loop():
        for qi in qs:
            pin.forwardKinematics(arm.model, data, qi)
            pin.updateFramePlacement(arm.model, data, fid)

    t_fk = best_of(fk_loop)

    res = [
        Figure("dataset samples/s", n_samples / t_gen),
        Figure("bare rnea loop samples/s", n_samples / t_bare),
        Figure("dataset vs bare rnea loop (ratio)", t_bare / t_gen, ">= 1"),
        Figure("Arm.inverse_dynamics vs bare rnea loop (ratio)", t_bare / t_id),
        Figure("mj_inverse vs bare rnea loop (ratio)", t_bare_mj / t_mj),
        Figure("IK points/s (position)", n_ik / t_ik_pos),
        Figure("IK points/s (position + pen axis)", n_ik / t_ik_axis),
        Figure("IK cost per point in FK calls (position)", (t_ik_pos / n_ik) / (t_fk / n_ik)),
    ]
    print_figures(res)
    return res


if __name__ == "__main__":
    main()
