"""The policies that need no learning: the open-loop trot plays the action set's trot, the random one is seeded."""

from __future__ import annotations

from dqn_decision.policies import OpenLoopTrot, RandomPolicy


def test_the_random_policy_is_uniform_over_the_actions_and_seeded():
    policy = RandomPolicy(9, seed=5)
    actions = [policy(None) for _ in range(900)]
    assert policy.name == "random" and all(type(a) is int for a in actions)
    assert set(actions) == set(range(9)) and max(actions.count(a) for a in range(9)) < 140
    policy.reset()
    again = RandomPolicy(9, seed=5)
    assert [again(None) for _ in range(900)] == actions, "the same seed, the same actions"
    other = RandomPolicy(9, seed=6)
    assert [other(None) for _ in range(900)] != actions
    default, zero = RandomPolicy(9), RandomPolicy(9, seed=0)
    assert [default(None) for _ in range(50)] == [zero(None) for _ in range(50)]


def test_the_open_loop_trot_asks_the_unwrapped_env_for_its_trot_action():
    class Env:
        decisions = 0

        def trot_action(self):
            self.decisions += 1
            return 4 + self.decisions

    class Wrapper:
        unwrapped = Env()

    policy = OpenLoopTrot(Wrapper())
    policy.reset()
    assert policy.name == "open-loop trot" and [policy(None), policy(None)] == [5, 6]
