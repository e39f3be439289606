"""The PD law and joint-vector validation."""

import numpy as np
import pytest

from joint_executor.pd import InvalidCommand, PDController, PDGains, validate_joint_vector

LOWER, UPPER = -np.ones(12), np.ones(12)


def test_pd_law():
    pd = PDController(PDGains(kp_nm_per_rad=100.0, kd_nms_per_rad=2.0, torque_limit_nm=1000.0), LOWER, UPPER)
    q = np.linspace(-0.5, 0.5, 12)
    qd = np.linspace(1.0, -1.0, 12)
    targets = np.full(12, 0.1)
    assert np.allclose(pd.compute(targets, q, qd), 100.0 * (targets - q) - 2.0 * qd)


def test_pd_clamps_to_torque_limit():
    pd = PDController(PDGains(torque_limit_nm=5.0), LOWER, UPPER)
    tau = pd.compute(np.ones(12), -np.ones(12), np.zeros(12))
    assert np.all(tau == 5.0)
    tau = pd.compute(-np.ones(12), np.ones(12), np.zeros(12))
    assert np.all(tau == -5.0)


def test_per_joint_gains():
    kp = tuple(float(i) for i in range(12))
    pd = PDController(PDGains(kp_nm_per_rad=kp, kd_nms_per_rad=0.0), LOWER, UPPER)
    assert np.allclose(pd.compute(np.full(12, 0.5), np.zeros(12), np.zeros(12)), np.array(kp) * 0.5)


def test_compute_into_buffer():
    pd = PDController(PDGains(), LOWER, UPPER)
    out = np.empty(12)
    result = pd.compute(np.zeros(12), np.full(12, 0.01), np.zeros(12), out=out)
    assert result is out and np.allclose(out, -3.0)


def test_targets_clamped_to_joint_ranges():
    pd = PDController(PDGains(), LOWER, UPPER)
    assert np.array_equal(pd.validate_targets(np.r_[5.0, -5.0, np.zeros(10)])[:3], [1.0, -1.0, 0.0])


@pytest.mark.parametrize("bad", [np.zeros(11), np.zeros(13), np.r_[np.zeros(11), np.nan], np.r_[np.zeros(11), -np.inf],
                                 ["a"] * 12, None])
def test_bad_vectors_rejected(bad):
    with pytest.raises(InvalidCommand):
        validate_joint_vector(bad)


@pytest.mark.parametrize("kwargs", [{"kp_nm_per_rad": -1.0}, {"kd_nms_per_rad": float("nan")}, {"torque_limit_nm": 0.0},
                                    {"kp_nm_per_rad": (1.0, 2.0)}])
def test_bad_gains_rejected(kwargs):
    with pytest.raises(ValueError):
        PDGains(**kwargs)


def test_hold_latches_then_settles_to_the_stance():
    from joint_executor.hold import hold_targets

    latched, stance = np.zeros(12), np.ones(12)
    assert np.array_equal(hold_targets(latched, stance, 0.0, 0.2), latched)
    assert np.allclose(hold_targets(latched, stance, 0.1, 0.2), 0.5)
    assert np.allclose(hold_targets(latched, stance, 0.2, 0.2), stance)
    assert np.allclose(hold_targets(latched, stance, 5.0, 0.2), stance)
    assert np.array_equal(hold_targets(latched, stance, 5.0, 0.0), latched)
