"""Policy files: safetensors tensors + a JSON sidecar with the policy contract; the shipped policies by name.

Nothing here unpickles: a file that is not safetensors is refused. Files are written atomically (temp file in the
same folder, flush, fsync, os.replace, fsync of the folder); the sidecar is written last and holds the SHA-256 of
the tensors, so a half-written file never validates. Loading a policy needs numpy only, not torch.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from .contract import CheckpointError, PolicyContract, check_contract
from .network import GreedyPolicy, network_from

FORMAT = "bionic-dog-dqn"
VERSION = 1
POLICY_FILE = "policy.safetensors"


def default_policy_path() -> Path:
    """The policy shipped with the package."""
    return Path(__file__).resolve().parent / "data" / POLICY_FILE


SHIPPED_POLICIES = {"shipped": POLICY_FILE, "robust": "policy_robust.safetensors", "careful": "policy_careful.safetensors",
                    "command": "policy_command.safetensors"}
"""Policies in the package's data/: the default (flat ground), two trained on terrain with randomized dynamics (robust;
careful: a slower walk with the roll reflex, which falls less on steps and slopes and crawls up them), and the
command-following one (velocity commands on cmd_vel, turning with the bound)."""


def named_policy_path(name: str) -> Path | None:
    """The data/ file of a shipped policy's name (shipped, robust, careful, command), or None for any other name."""
    return default_policy_path().with_name(SHIPPED_POLICIES[name]) if name in SHIPPED_POLICIES else None


# --------------------------------------------------------------------- files
def sidecar_path(path) -> Path:
    """The JSON sidecar of a tensors file (or the sidecar itself)."""
    return Path(path).with_suffix(".json")


def tensors_path(path) -> Path:
    return Path(path).with_suffix(".safetensors")


def write_atomic(path, data: bytes) -> None:
    """Write `data` to `path` so that a crash leaves either the old file or the new one, never a mix."""
    path = Path(path)
    tmp = path.parent / f".{path.name}.{os.getpid()}.tmp"
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def save_pair(path, tensors: dict[str, np.ndarray], sidecar: dict) -> Path:
    """Write `tensors` (safetensors) and then their JSON sidecar, both atomically; returns the tensors path."""
    from safetensors.numpy import save

    path = tensors_path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = save({k: np.ascontiguousarray(v) for k, v in tensors.items()})
    write_atomic(path, blob)
    sidecar = {"format": FORMAT, "version": VERSION, "tensors_file": path.name,
               "tensors_sha256": hashlib.sha256(blob).hexdigest(), **sidecar}
    write_atomic(sidecar_path(path), (json.dumps(sidecar, indent=1, default=_json_scalar) + "\n").encode())
    return path


def _json_scalar(value):
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def load_pair(path, kind: str) -> tuple[dict[str, np.ndarray], dict]:
    """The tensors and sidecar of a `kind` file (policy or training), checked: CheckpointError when they are not valid."""
    from safetensors.numpy import load

    path = tensors_path(path)
    side = sidecar_path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    if not side.is_file():
        raise CheckpointError(f"{side}: the checkpoint's JSON sidecar is missing (incomplete write?)")
    try:
        meta = json.loads(side.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{side}: unreadable sidecar ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT or meta.get("version") != VERSION:
        raise CheckpointError(f"{side}: not a {FORMAT} v{VERSION} sidecar")
    if meta.get("kind") not in (kind, "training") or (kind == "training" and meta.get("kind") != "training"):
        raise CheckpointError(f"{side}: holds a {meta.get('kind')!r} checkpoint, a {kind!r} one is needed")
    blob = path.read_bytes()
    if blob[:1] == b"\x80" or blob[:2] == b"PK":
        raise CheckpointError(f"{path}: a pickle / torch.save file; refused, since unpickling can run code")
    if hashlib.sha256(blob).hexdigest() != meta.get("tensors_sha256"):
        raise CheckpointError(f"{path}: contents do not match the sidecar's SHA-256 (truncated or corrupted)")
    try:
        tensors = load(blob)
    except Exception as exc:  # safetensors raises its own error type for malformed headers
        raise CheckpointError(f"{path}: not a valid safetensors file ({exc})") from None
    for name, array in tensors.items():
        if array.dtype.kind == "f" and not np.all(np.isfinite(array)):
            raise CheckpointError(f"{path}: tensor {name!r} holds non-finite values")
    return tensors, meta


def load_policy(path=None, expected: PolicyContract | None = None) -> GreedyPolicy:
    """The greedy policy in `path` (a policy or training checkpoint; default: the shipped policy).

    Raises CheckpointError for a missing/truncated/non-finite/non-safetensors file and PolicyContractError when
    the file's contract differs from `expected`. A `.onnx` file is run by onnxruntime (dqn_decision.onnx_policy).
    """
    if path is not None and Path(path).suffix == ".onnx":
        from .onnx_policy import OnnxPolicy

        return OnnxPolicy(path, expected)
    path = tensors_path(path if path is not None else default_policy_path())
    tensors, meta = load_pair(path, "policy")
    contract = check_contract(meta, expected, path)
    prefix = "q." if meta["kind"] == "training" else ""
    return network_from(tensors, prefix, contract, meta)
