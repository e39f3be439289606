"""Action sets, the trot generator and observations."""

import numpy as np
import pytest

from dqn_decision.actions import ActionSetConfig, PaperPoseActions, PhaseStrideActions, make_action_set
from dqn_decision.gait import TrotConfig, foot_offset, trot_targets
from dqn_decision.observation import build_observation, observation_size
from sim_bridge import robot

TROT = TrotConfig()


def test_phase_stride_has_twelve_actions_and_the_trot():
    actions = PhaseStrideActions(TROT, ActionSetConfig(), 0.05)
    assert actions.n == 12
    assert actions.decode(actions.trot_action(0)) == (1.0, TROT.stride_m)
    assert {actions.decode(a) for a in range(12)} == {(r, s) for r in (0.75, 1.0, 1.25) for s in (0.0, 0.1, 0.2, 0.3)}


def test_stride_change_is_rate_limited_and_phase_advances():
    actions = PhaseStrideActions(TROT, ActionSetConfig(max_stride_change_m=0.05), 0.05)
    biggest = 11  # rate 1.25, stride 0.3
    strides = []
    for _ in range(8):
        actions.targets(biggest)
        strides.append(actions.stride_m)
    assert strides == pytest.approx([0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.3, 0.3])
    assert actions.phase == pytest.approx((8 * 1.25 * TROT.frequency_hz * 0.05) % 1.0)
    actions.reset()
    assert actions.phase == 0.0 and actions.stride_m == 0.0


def test_zero_stride_trot_marches_in_place():
    x, z = foot_offset(0.75, 0.0, TROT)
    assert x == pytest.approx(0.0) and z == pytest.approx(TROT.swing_height_m - TROT.stance_height_m)


def test_trot_pairs_are_diagonal():
    targets = trot_targets(0.3, 0.2, TROT).reshape(4, 3)
    fl, fr, hl, hr = targets
    assert np.allclose(fl, hr) and np.allclose(fr, hl) and not np.allclose(fl, fr)


def test_paper_pose_library():
    actions = PaperPoseActions(TROT, ActionSetConfig(), 0.05)
    assert actions.poses.shape == (12, 12)
    assert len({tuple(np.round(p, 6)) for p in actions.poses}) == 12
    assert np.array_equal(actions.targets(3), actions.poses[3])
    assert [actions.trot_action(k) for k in range(13)] == [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 0, 1]


@pytest.mark.parametrize("bad", [-1, 12, 2.5, "x"])
def test_bad_action_rejected(bad):
    actions = make_action_set("phase_stride", TROT, ActionSetConfig(), 0.05)
    with pytest.raises((ValueError, TypeError)):
        actions.targets(bad)


def test_unknown_action_set():
    with pytest.raises(ValueError, match="unknown action set"):
        make_action_set("nope", TROT, ActionSetConfig(), 0.05)


def test_bad_configs():
    with pytest.raises(ValueError):
        ActionSetConfig(phase_rates=(1.0,))
    with pytest.raises(ValueError):
        TrotConfig(frequency_hz=0.0)
    with pytest.raises(ValueError):
        PhaseStrideActions(TrotConfig(stride_m=0.25), ActionSetConfig(), 0.05)


def test_observations():
    a, b = np.arange(12.0), -np.arange(12.0)
    paper = build_observation("paper", a, b)
    assert paper.shape == (observation_size("paper"),) == (24,)
    assert np.array_equal(paper[:12], a) and np.array_equal(paper[12:], b)
    ext = build_observation("extended", a, b, (1.0, 0.0, 0.0, 0.0), np.zeros(3), np.zeros(12), np.ones(12), 0.25, 0.2)
    assert ext.shape == (observation_size("extended"),)
    assert ext.dtype == np.float32
    assert ext[24:26] == pytest.approx([0.0, 0.0])
    assert ext[-3:] == pytest.approx([1.0, 0.0, 0.2], abs=1e-6)
    with pytest.raises(ValueError):
        observation_size("x")


def test_trot_targets_within_joint_ranges():
    from sim_bridge.physics import DogPhysics

    physics = DogPhysics()
    for phase in np.linspace(0.0, 1.0, 25, endpoint=False):
        for stride in (0.0, 0.3):
            t = trot_targets(phase, stride, TrotConfig(stride_m=0.3))
            assert np.all(t >= physics.joint_lower_rad) and np.all(t <= physics.joint_upper_rad)
    assert len(robot.JOINT_NAMES) == 12
