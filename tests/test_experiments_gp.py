"""Tests of the inverse-dynamics experiments (SARCOS learning curves, iiwa control)."""
from __future__ import annotations

import numpy as np
import pytest

from lfdtext.experiments import registry
from lfdtext.experiments import inverse_dynamics as invdyn


def test_registered():
    reg = registry()
    assert "sarcos-mtgp" in reg and "iiwa-control" in reg


def test_sarcos_split_is_fixed_and_disjoint():
    X, Y, pool, test = invdyn.sarcos_split()
    assert X.shape == (4449, 21) and Y.shape == (4449, 7)
    assert len(test) == 1000 and len(pool) == 3449
    assert np.intersect1d(pool, test).size == 0
    assert np.array_equal(np.sort(np.concatenate([pool, test])), np.arange(4449))
    _, _, pool2, test2 = invdyn.sarcos_split()
    np.testing.assert_array_equal(test, test2)
    with pytest.raises(ValueError, match="n_test"):
        invdyn.sarcos_split(n_test=0)


def test_learning_curves_shapes_and_sanity():
    c = invdyn.learning_curves([40], 1, random_state=0)
    assert c["gpr"].shape == (1, 1, 7) and c["mtgp"].shape == (1, 1, 7)
    assert np.all(np.isfinite(c["gpr"])) and np.all(np.isfinite(c["mtgp"]))
    # even 40 examples beat predicting the mean torque on every joint
    assert np.all(c["gpr"] < 1.0) and np.all(c["mtgp"] < 1.0)
    R = c["task_correlation"][0, 0]
    np.testing.assert_allclose(np.diag(R), 1.0)
    assert np.all(np.linalg.eigvalsh(R) > -1e-10)
    table = invdyn._table(c)
    assert table.column("model") == ["GPR", "multi-task GPR"]
    with pytest.raises(ValueError, match="repeats"):
        invdyn.learning_curves([40], 0)


def test_iiwa_residual_learning_and_tracking():
    models = invdyn.iiwa_residual_models(n_data=400, n_train=80, random_state=0)
    s = models["nmse"]
    # learning the residual must beat the nominal rigid-body model on average
    assert np.mean(s["nominal + GPR"]) < np.mean(s["nominal rigid body"])
    assert np.mean(s["nominal + multi-task GPR"]) < np.mean(s["nominal rigid body"])
    tr = invdyn.tracking_comparison(models, duration=0.6)
    res = tr["results"]
    assert set(res) == {"PD", "PD + exact rigid body", "PD + nominal rigid body",
                        "PD + nominal + GPR", "PD + nominal + multi-task GPR"}
    # a dynamics feed-forward term beats PD alone
    assert res["PD + exact rigid body"].ee_rms < res["PD"].ee_rms
    table = invdyn._tracking_table(tr)
    assert len(table.rows) == 5
