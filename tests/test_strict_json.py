"""Every JSON the commands write is strict JSON: an undefined number is null, never NaN or Infinity."""

import json
import math

import numpy as np
import pytest

from dog_common import strict_json


def strict_loads(text: str):
    """`json.loads` that refuses NaN, Infinity and -Infinity, as JavaScript's JSON.parse does."""
    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_the_strict_parser_refuses_nan():
    with pytest.raises(ValueError, match="NaN"):
        strict_loads(json.dumps({"x": math.nan}))


def test_non_finite_numbers_become_null_at_any_depth():
    value = {"a": math.nan, "b": [1.5, math.inf, (-math.inf, 2)], "c": np.float64("nan"), "d": np.array([1.0, np.nan]),
             "e": {"f": np.float32(0.25), "g": "NaN", "h": None, "i": True, "j": 3}}
    assert strict_loads(strict_json.dumps(value)) == {
        "a": None, "b": [1.5, None, [None, 2]], "c": None, "d": [1.0, None],
        "e": {"f": 0.25, "g": "NaN", "h": None, "i": True, "j": 3}}


def test_dog_eval_json_is_strict_and_an_undefined_fall_time_is_null(tmp_path, capsys):
    from dog_learning import checkpoint as ckpt
    from dog_learning.agent import PRESETS, DQNAgent
    from dog_learning.env import EnvConfig
    from dog_learning.evaluate import main

    agent = DQNAgent(56, 12, PRESETS["tuned"], seed=0)
    path = ckpt.save_policy(agent, tmp_path / "policy.safetensors", ckpt.policy_contract(EnvConfig(observation="extended"), "tuned"))
    assert main(["--policy", str(path), "--episodes", "1", "--episode-s", "0.3", "--no-baseline", "--json"]) == 0
    out = strict_loads(capsys.readouterr().out)
    dqn = out["results"][str(path)]["dqn"]
    assert dqn["falls"] == 0 and dqn["fall_time_s"] is None, "no fall: the fall time is undefined"
    assert isinstance(dqn["forward_speed_mps"], float)


def test_keyword_arguments_reach_json_and_what_json_would_write_as_nan_is_refused():
    import io

    assert strict_json.dumps({"a": [1, math.nan]}, indent=1) == '{\n "a": [\n  1,\n  null\n ]\n}'
    stream = io.StringIO()
    strict_json.dump({"b": math.inf}, stream, sort_keys=True, separators=(",", ":"))
    assert stream.getvalue() == '{"b":null}'
    with pytest.raises(ValueError, match="not JSON compliant"):
        strict_json.dumps({"c": object()}, default=lambda obj: math.nan)
