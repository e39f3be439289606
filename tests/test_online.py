"""dog_learning.online: online training's transitions, matched by step whichever of the state and the reward of a
period's end comes first, and reward_terms refused unless whole and finite."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dog_common.messages import MessageRejected
from dog_learning.online import TERM_LABELS, Transition, TransitionMatcher, period_reward


def _obs(step: int) -> np.ndarray:
    return np.full(3, float(step))


def _terms(r_total=0.0, fell=0.0, truncated=0.0) -> np.ndarray:
    data = np.arange(len(TERM_LABELS), dtype=np.float64) * 0.01
    data[TERM_LABELS.index("r_total")], data[TERM_LABELS.index("fell")] = r_total, fell
    data[TERM_LABELS.index("truncated")] = truncated
    return data


def test_reward_terms_give_the_periods_reward_and_end():
    assert len(TERM_LABELS) == 7 and {"r_total", "fell", "truncated"} <= set(TERM_LABELS)
    assert period_reward(_terms(1.25)) == (1.25, False, False)
    assert period_reward(_terms(-2.0, fell=1.0)) == (-2.0, True, False)
    assert period_reward(_terms(0.5, truncated=1.0)) == (0.5, False, True)
    r, fell, truncated = period_reward(_terms(3.0))
    assert type(r) is float and type(fell) is bool and type(truncated) is bool


@pytest.mark.parametrize("data, reason, text", [
    (np.zeros(6), "length", "reward_terms with 6 terms, not 7"),
    (np.zeros(8), "length", "reward_terms with 8 terms, not 7"),
    (np.zeros((7, 1)), "length", "reward_terms with 7 terms, not 7"),
    (_terms(math.nan), "non_finite", "reward_terms with a term that is not finite"),
    (np.r_[_terms()[:6], math.inf], "non_finite", "reward_terms with a term that is not finite"),
])
def test_reward_terms_are_refused_unless_whole_and_finite(data, reason, text):
    with pytest.raises(MessageRejected) as refused:
        period_reward(data)
    assert (refused.value.reason, str(refused.value)) == (reason, text)


def test_a_decision_completes_when_its_periods_state_and_reward_are_both_in():
    m = TransitionMatcher(steps_per_decision=10)
    assert m.state(0, _obs(0)) is None
    m.decided(0, _obs(0), 4)
    assert m.reward(10, 0.5, False, False) is None, "the state at step 10 is not in yet"
    t = m.state(10, _obs(10))
    assert isinstance(t, Transition) and t.action == 4 and t.reward == 0.5 and (t.fell, t.truncated) == (False, False)
    assert t.obs.tolist() == [0.0] * 3 and t.next_obs.tolist() == [10.0] * 3
    m.decided(10, _obs(10), 2)
    assert m.state(20, _obs(20)) is None, "state first this time"
    t = m.reward(20, 0.25, False, False)
    assert (t.action, t.reward, t.next_obs.tolist()) == (2, 0.25, [20.0] * 3)
    assert m.episode_return == 0.75
    assert (m.open, list(m.obs_at), m.reward_at) == ({}, [0], {}), "only the first state, which ends no period, stays"


def test_a_reward_for_no_open_decision_waits_and_the_wrong_step_matches_nothing():
    m = TransitionMatcher(5)
    m.decided(0, _obs(0), 1)
    assert m.reward(4, 1.0, False, False) is None and m.state(4, _obs(4)) is None, "step 4 is no period's end"
    assert m.reward(6, 1.0, False, False) is None and m.state(6, _obs(6)) is None
    assert list(m.open) == [5] and m.episode_return == 0.0
    assert m.state(5, _obs(5)) is None
    t = m.reward(5, 2.0, False, True)
    assert (t.obs.tolist(), t.action, t.reward, t.next_obs.tolist(), t.fell, t.truncated) == (
        [0.0] * 3, 1, 2.0, [5.0] * 3, False, True)
    assert sorted(m.obs_at) == [4, 6] and sorted(m.reward_at) == [4, 6], "the unmatched ones stay"


def test_the_last_period_ends_the_episode_until_a_new_one():
    m = TransitionMatcher(10)
    m.decided(0, _obs(0), 3)
    m.state(10, _obs(10))
    t = m.reward(10, -1.0, True, False)
    assert t.fell and m.ended and m.episode_return == -1.0
    m.decided(10, _obs(10), 5)
    assert m.open == {}, "no decision opens after the episode's last period"
    m.reward(20, 9.0, False, False)
    m.new_episode()
    assert (m.open, m.obs_at, m.reward_at, m.episode_return, m.ended) == ({}, {}, {}, 0.0, False)
    m.decided(0, _obs(0), 1)
    assert list(m.open) == [10]
    m.state(10, _obs(10))
    assert m.reward(10, 0.5, False, True).truncated and m.ended, "a time limit ends it too"
