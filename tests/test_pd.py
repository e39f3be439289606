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
    latched, stance = np.full(12, 0.3), np.full(12, 0.9)
    assert np.allclose(hold_targets(latched, stance, 0.1, 0.2), 0.6), "halfway between the two poses"


def test_invalid_commands_say_what_and_why():
    from joint_executor.pd import InvalidCommand

    cases = [
        (np.zeros(11), "length", r"^joint targets: expected 12 values, got shape \(11,\)$"),
        (np.r_[np.zeros(3), np.nan, np.zeros(7), np.inf], "non_finite", r"^joint targets: non-finite values at indices \[3, 11\]$"),
        (["a"] * 12, "not_numeric", r"^joint targets: not numeric \(.+\)$"),
    ]
    for values, reason, message in cases:
        with pytest.raises(InvalidCommand, match=message) as info:
            validate_joint_vector(values)
        assert info.value.reason == reason
        with pytest.raises(InvalidCommand, match=message.replace("joint targets", "joint targets", 1)):
            PDController(PDGains(), LOWER, UPPER).validate_targets(values)
    with pytest.raises(InvalidCommand, match=r"^joint efforts: expected 12"):
        validate_joint_vector(np.zeros(3), "joint efforts")
    plain = InvalidCommand("bad")
    assert str(plain) == "bad" and plain.reason == "invalid"
    assert validate_joint_vector(list(range(12))).dtype == np.float64


def test_target_range_check_with_a_tolerance():
    from joint_executor.pd import InvalidCommand

    pd = PDController(PDGains(), LOWER, UPPER)
    edge = np.r_[-1.1, 1.1, np.zeros(10)]  # exactly at the widened ends: accepted, clamped to the ranges
    assert np.array_equal(pd.check_targets(edge, 0.1), np.r_[-1.0, 1.0, np.zeros(10)])
    for i, value in ((2, -1.5), (3, 1.6)):
        targets = np.zeros(12)
        targets[i] = value
        targets[11] = 2.0
        with pytest.raises(InvalidCommand, match=rf"^joint targets: 2 outside the joint ranges by more than 0.1 rad "
                                                 rf"\(first: index {i}, {value:g} rad, range \[-1.0000, 1.0000\]\)$") as info:
            pd.check_targets(targets, 0.1)
        assert info.value.reason == "out_of_range"
    with pytest.raises(InvalidCommand) as info:
        pd.check_targets(np.r_[np.nan, np.zeros(11)], 0.1)
    assert info.value.reason == "non_finite"


def test_gains_and_ranges_are_checked_with_their_names():
    with pytest.raises(ValueError, match=r"^kp_nm_per_rad must be finite and >= 0 \(one value or 12\), got -1.0$"):
        PDGains(kp_nm_per_rad=-1.0)
    with pytest.raises(ValueError, match=r"^kd_nms_per_rad must be finite and >= 0"):
        PDGains(kd_nms_per_rad=None)  # a missing gain is refused by name, not with a numpy type error
    with pytest.raises(ValueError, match=r"^torque_limit_nm must be > 0$"):
        PDGains(torque_limit_nm=(1.0,) * 11 + (0.0,))
    gains = PDGains(kp_nm_per_rad=300, kd_nms_per_rad=8)
    assert gains.vector("kp_nm_per_rad").dtype == np.float64 and np.all(gains.vector("kp_nm_per_rad") == 300.0)
    assert PDController(gains, LOWER, UPPER).gains is gains
    message = r"^joint ranges must be two 12-vectors with lower <= upper$"
    for lower, upper in ((np.zeros(11), np.ones(12)), (np.zeros(12), np.ones(11)), (np.ones(12), np.zeros(12))):
        with pytest.raises(ValueError, match=message):
            PDController(gains, lower, upper)
    pinned = PDController(gains, np.zeros(12), np.zeros(12))  # lower == upper is a joint pinned in place
    assert np.array_equal(pinned.validate_targets(np.ones(12)), np.zeros(12))


def test_target_range_check_reports_a_wrong_length_as_joint_targets():
    from joint_executor.pd import InvalidCommand

    with pytest.raises(InvalidCommand, match=r"^joint targets: expected 12 values, got shape \(11,\)$"):
        PDController(PDGains(), LOWER, UPPER).check_targets(np.zeros(11), 0.1)
