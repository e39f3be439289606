"""ONNX policies: the deployment contract written beside an exported network, and the greedy policy that runs one.

An exported policy is two files: `NAME.onnx` (input `observation` float32 [batch, observation_size], output
`q_values` float32 [batch, n_actions]) and `NAME.contract.json` (the observation layout, the action set, the joint
order, the decision period and PD gains, and the SHA-256 of the ONNX file). Running one needs onnxruntime and numpy.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from dog_common.robots import get_robot

from .contract import CheckpointError, PolicyContract, check_contract
from .observation import observation_layout

FORMAT = "bionic-dog-dqn-onnx"
VERSION = 1
INPUT_NAME = "observation"
OUTPUT_NAME = "q_values"


def contract_path(onnx_path) -> Path:
    """The JSON contract written beside an ONNX policy."""
    return Path(onnx_path).with_suffix(".contract.json")


def action_table(contract: PolicyContract, robot: str = "") -> list[dict]:
    """What each output index asks for, decoded by the contract's action set (and its own steering settings)."""
    from .actions import SteeringActions, make_action_set
    from .contract import controller_config_for

    c = controller_config_for(contract, robot=robot or contract.robot)
    action_set = make_action_set(c.action_set, c.trot, c.actions, c.decision_period_s, c.steering, c.spec)
    if isinstance(action_set, SteeringActions):
        s = action_set.config
        rows = []
        for i in range(action_set.n):
            stride, turn = action_set.decode(i)
            row = {"index": i, "stride_correction": stride, "turn_correction": turn,
                   "stride_correction_m": stride * s.stride_correction_m, "turn_correction_m": turn * s.turn_correction_m}
            if s.turn_gait == "bound":
                row["bound_turn_correction_m"] = turn * s.bound_turn_correction_m
            rows.append(row)
        return rows
    if hasattr(action_set, "decode"):
        return [dict(zip(("index", "phase_rate", "stride_m"), (i, *action_set.decode(i)))) for i in range(action_set.n)]
    return [{"index": i, "pose_phase": i / action_set.n, "joint_targets_rad": action_set.poses[i].tolist()}
            for i in range(action_set.n)]


def contract_document(contract: PolicyContract, onnx_bytes: bytes, onnx_name: str, source: str, robot: str = "") -> dict:
    """The JSON contract of an exported policy (`robot`: a name or spec file of the contract's robot; empty = its name)."""
    return {
        "format": FORMAT, "version": VERSION, "onnx_file": onnx_name, "onnx_sha256": hashlib.sha256(onnx_bytes).hexdigest(),
        "source": source,
        "input": {"name": INPUT_NAME, "dtype": "float32", "shape": ["batch", contract.observation_size]},
        "output": {"name": OUTPUT_NAME, "dtype": "float32", "shape": ["batch", contract.n_actions],
                   "meaning": "Q-value of each action; the greedy action is the argmax"},
        "observation_layout": observation_layout(contract.observation, get_robot(robot or contract.robot)),
        "action_table": action_table(contract, robot),
        "contract": contract.to_json(),
    }


class OnnxPolicy:
    """The greedy action of an exported Q-network, run by onnxruntime: callable obs → action index."""

    def __init__(self, path, expected: PolicyContract | None = None) -> None:
        path = Path(path)
        side = contract_path(path)
        if not path.is_file():
            raise CheckpointError(f"{path}: no such ONNX policy file")
        if not side.is_file():
            raise CheckpointError(f"{side}: the ONNX policy's contract is missing")
        try:
            meta = json.loads(side.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise CheckpointError(f"{side}: unreadable contract ({exc})") from None
        if not isinstance(meta, dict) or meta.get("format") != FORMAT or meta.get("version") != VERSION:
            raise CheckpointError(f"{side}: not a {FORMAT} v{VERSION} contract")
        blob = path.read_bytes()
        if hashlib.sha256(blob).hexdigest() != meta.get("onnx_sha256"):
            raise CheckpointError(f"{path}: contents do not match the contract's SHA-256 (truncated or another file)")
        self.contract = check_contract(meta, expected, path)
        import onnxruntime

        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = options.inter_op_num_threads = 1  # a tiny network: one thread is fastest
        try:
            self.session = onnxruntime.InferenceSession(blob, options, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own error types for a malformed model
            raise CheckpointError(f"{path}: not a loadable ONNX model ({exc})") from None
        inputs, outputs = self.session.get_inputs(), self.session.get_outputs()
        if [i.name for i in inputs] != [INPUT_NAME] or OUTPUT_NAME not in [o.name for o in outputs]:
            raise CheckpointError(f"{path}: the model must take {INPUT_NAME!r} and give {OUTPUT_NAME!r}")
        if inputs[0].shape[-1] != self.contract.observation_size or outputs[0].shape[-1] != self.contract.n_actions:
            raise CheckpointError(f"{path}: network {inputs[0].shape}→{outputs[0].shape} does not fit the contract "
                                       f"{self.contract.observation_size}→{self.contract.n_actions}")
        self.meta = meta
        self.name = "DQN (ONNX)"

    def q_values(self, obs) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float32)
        if x.shape[-1] != self.contract.observation_size:
            raise ValueError(f"observation of size {x.shape[-1]}, the policy needs {self.contract.observation_size}")
        batch = x.reshape(-1, x.shape[-1])
        q = self.session.run([OUTPUT_NAME], {INPUT_NAME: batch})[0]
        return q.reshape(*x.shape[:-1], q.shape[-1])

    def __call__(self, obs) -> int:
        return int(np.argmax(self.q_values(obs)))

    def reset(self) -> None:
        pass
