"""dog-export: a policy file as ONNX (observation in, Q-values out) with its deployment contract beside it."""

from __future__ import annotations

import argparse
import dataclasses
import io
import logging
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dog_common import strict_json
from dog_common.flags import add_dataclass_flags
from dqn_decision.onnx_policy import INPUT_NAME, OUTPUT_NAME, contract_document, contract_path

from . import checkpoint as ckpt


@dataclass(frozen=True)
class ExportConfig:
    """What to export and where."""

    policy: str = ""
    """Policy or training checkpoint (.safetensors) to export, or a shipped policy's name (shipped, robust, careful, command); empty = the shipped policy."""
    robot: str = ""
    """Robot the policy drives: a name in dog_common.robots.ROBOTS or a robot spec file (.yaml); empty = the one its contract names (another is refused)."""
    out: str = "policy.onnx"
    """ONNX file to write; the contract goes beside it as NAME.contract.json."""
    opset: int = 18
    """ONNX opset of the exported graph."""


def torch_network(policy: ckpt.GreedyPolicy):
    """A torch module that computes exactly `policy.q_values` (ReLU body, linear head, optional dueling value)."""
    import torch

    def linear(w, b):
        layer = torch.nn.Linear(w.shape[0], w.shape[1])
        with torch.no_grad():
            layer.weight.copy_(torch.from_numpy(np.ascontiguousarray(w.T)))
            layer.bias.copy_(torch.from_numpy(b))
        return layer

    class QNetwork(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            body = []
            for w, b in policy.layers:
                body += [linear(w, b), torch.nn.ReLU()]
            self.body = torch.nn.Sequential(*body)
            self.head = linear(*policy.head)
            self.value = None if policy.value is None else linear(*policy.value)

        def forward(self, observation):
            h = self.body(observation)
            q = self.head(h)
            if self.value is not None:
                q = self.value(h) + q - q.mean(dim=-1, keepdim=True)
            return q

    return QNetwork().eval()


def onnx_bytes(policy: ckpt.GreedyPolicy, opset: int = ExportConfig.opset) -> bytes:
    """The ONNX model of `policy` with a dynamic batch dimension."""
    import torch

    net = torch_network(policy)
    example = torch.zeros(1, policy.contract.observation_size)
    buffer = io.BytesIO()
    logging.getLogger("torch.onnx").setLevel(logging.ERROR)  # it logs each optional torchvision op it skips
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the exporter's own deprecation notices
        program = torch.onnx.export(net, (example,), None, input_names=[INPUT_NAME], output_names=[OUTPUT_NAME],
                                    dynamic_shapes=({0: torch.export.Dim("batch")},), dynamo=True, opset_version=opset,
                                    external_data=False, verbose=False)
    program.save(buffer, external_data=False)
    return buffer.getvalue()


def policy_source(name: str) -> Path:
    """The file of --policy: a shipped policy's name, a path, or empty for the shipped policy."""
    return ckpt.named_policy_path(name) or (Path(name) if name else ckpt.default_policy_path())


def check_sizes(blob: bytes, document: dict, source) -> None:
    """CheckpointError unless the exported model's input and output are as wide as its contract's observation and actions."""
    import onnxruntime

    session = onnxruntime.InferenceSession(blob, providers=["CPUExecutionProvider"])
    inputs, outputs = session.get_inputs()[0].shape[-1], session.get_outputs()[0].shape[-1]
    contract = document["contract"]
    layout = sum(block["size"] for block in document["observation_layout"])
    if not inputs == contract["observation_size"] == layout:
        raise ckpt.CheckpointError(
            f"{source}: the network takes {inputs} inputs, its contract says observation_size "
            f"{contract['observation_size']} and observation {contract['observation']!r} (robot {contract['robot']!r}) "
            f"has {layout}; not exported")
    if not outputs == contract["n_actions"] == len(document["action_table"]):
        raise ckpt.CheckpointError(
            f"{source}: the network gives {outputs} Q-values, its contract says n_actions {contract['n_actions']} and "
            f"action set {contract['action_set']!r} has {len(document['action_table'])}; not exported")


def export(config: ExportConfig) -> tuple[Path, Path]:
    """Write the ONNX file and its contract; returns both paths."""
    source = policy_source(config.policy)
    policy = ckpt.load_policy(source)
    robot = ckpt.check_robot(policy.contract, config.robot, str(source))
    out = Path(config.out)
    if out.suffix != ".onnx":
        raise ValueError(f"--out {out}: the file name must end in .onnx")
    blob = onnx_bytes(policy, config.opset)
    document = contract_document(policy.contract, blob, out.name, str(source), robot)
    check_sizes(blob, document, source)
    out.parent.mkdir(parents=True, exist_ok=True)
    ckpt.write_atomic(out, blob)
    ckpt.write_atomic(contract_path(out), (strict_json.dumps(document, indent=1) + "\n").encode())
    return out, contract_path(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="dog-export", description=__doc__)
    add_dataclass_flags(parser, ExportConfig)
    args = parser.parse_args(argv)
    config = ExportConfig(**{f.name: getattr(args, f.name) for f in dataclasses.fields(ExportConfig)})
    try:
        onnx_path, side = export(config)
    except (ckpt.CheckpointError, ValueError, OSError) as exc:
        print(f"dog-export: {exc}", file=sys.stderr)
        return 2
    print(f"dog-export: wrote {onnx_path} and {side}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
