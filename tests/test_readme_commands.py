"""The code blocks of README.md and docs/*.md, run: every command in them is either run here (long ones with
shortened arguments, in a temporary folder) or listed as skipped with the reason, so that the docs cannot drift from
the code.

A command is a line of a ```bash block (its trailing comment dropped) or a whole ```python block (keyed by its first
line); a command shown in several files is mapped once. Adding a command to a doc without mapping it here fails
test_every_doc_command_is_run_or_skipped.
"""

from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
from contextlib import redirect_stdout
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
TRAIN_SHORT = "--episode-s 0.5 --no-progress --no-tensorboard"


def doc_files() -> list[Path]:
    """README.md and every docs/*.md, in that order."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def doc_commands(text: str) -> list[str]:
    """The commands of one doc's bash and python code blocks, in order, whitespace normalised."""
    commands = []
    for lang, body in re.findall(r"```(\w*)\n(.*?)```", text, re.S):
        if lang in ("bash", "sh", "shell", "console"):
            for line in body.splitlines():
                command = re.sub(r"\s+#.*$", "", line).strip()
                if command and not command.startswith("#"):
                    commands.append(" ".join(command.split()))
        elif lang == "python":
            commands.append("python: " + body.strip().splitlines()[0])
    return commands


def all_doc_commands() -> dict[str, list[str]]:
    """Every command of the docs, in order of first appearance, with the docs (paths from the root) that show it."""
    found: dict[str, list[str]] = {}
    for path in doc_files():
        for command in doc_commands(path.read_text()):
            found.setdefault(command, []).append(str(path.relative_to(ROOT)))
    return found


@dataclass(frozen=True)
class Run:
    """Run the command as `shell` (with {run}, {tmp} and {bin} filled in) and check its result with `check`."""

    shell: str
    check: str
    """Name of the check function below."""


@dataclass(frozen=True)
class Skip:
    reason: str


COVERED_BY_MULTIPROCESS = "runs until Ctrl-C; run_dog.sh and its nodes are driven by tests/test_ros_multiprocess.py"
NEEDS_A_RUNNING_DOG = "needs the demo running; the ros2 stand-in's echo and hz are tested in tests/test_ros2_cli.py"
NEEDS_A_BAG = "needs a recorded bag; tests/test_bag.py records the running nodes and replays the bag"
USERS_ROBOT = ("a user's robot (path/to/spec.yaml is a placeholder); the custom-robot test in tests/ gives a copy of the "
               "bundled model through such a spec")

COMMANDS: dict[str, Run | Skip] = {
    # README.md: quick start
    "make demo": Skip("runs run_dog.sh --patrol 100 until Ctrl-C (tests/test_ros_multiprocess.py runs run_dog.sh and stops "
                      "it; bench/probes/probe_patrol.py runs --patrol)"),
    "make test": Skip("this suite is what it runs"),
    "source .venv/bin/activate": Run("bash -c 'source {root}/.venv/bin/activate && command -v ros2 dog-train'", "activate"),
    "ros2 topic echo /dog/reward": Skip(NEEDS_A_RUNNING_DOG),
    "ros2 topic hz /dog/joint_states": Skip(NEEDS_A_RUNNING_DOG),
    # docs/walking_core.md
    'python: import gymnasium as gym': Run("python-block", "gym_block"),
    # docs/training.md: DQN commands, shortened: 2 episodes of 0.5 s, the first run stopped after one episode as if killed.
    "dog-train --preset tuned --episodes 400 --seed 0 --out runs/NAME":
        Run("{bin}/dog-train --preset tuned --episodes 2 --seed 0 --out {run} --checkpoint-every 1 "
            f"--stop-after-episodes 1 {TRAIN_SHORT}", "train"),
    "dog-train --out runs/NAME --resume":
        Run(f"{{bin}}/dog-train --out {{run}} --resume --episodes 2 --checkpoint-every 1 {TRAIN_SHORT}", "resume"),
    "dog-eval --policy runs/NAME/policy.safetensors --episodes 20 --seed 0 [--push] [--json]":
        Run("{bin}/dog-eval --policy {run}/policy.safetensors --episodes 1 --episode-s 0.5 --seed 0 --push --json",
            "eval_json"),
    "dog-eval --policy runs/NAME --episodes 5":
        Run("{bin}/dog-eval --policy {run} --episodes 1 --episode-s 0.5", "eval_run"),
    "dog-report runs/NAME": Run("{bin}/dog-report {run} --episode-s 0.5", "report"),
    "dog-video --policy runs/NAME/policy.safetensors --out gait.gif":
        Run("{bin}/dog-video --policy {run}/policy.safetensors --out {tmp}/gait.gif --seconds 0.3 --width 64 "
            "--height 48", "video"),
    "python: from dqn_decision.contract import PolicyContractError, policy_contract": Run("python-block", "api_block"),
    # docs/ros_nodes.md
    "ros_ws/run_dog.sh": Skip(COVERED_BY_MULTIPROCESS),
    "ros_ws/run_dog.sh --lockstep": Skip(COVERED_BY_MULTIPROCESS),
    "ros_ws/run_dog.sh --policy PATH": Skip(COVERED_BY_MULTIPROCESS),
    "ros_ws/run_dog.sh --namespace dog2": Skip(COVERED_BY_MULTIPROCESS),
    "ros_ws/run_dog.sh --respawn-delay 0.5 --max-restarts 20": Skip(
        "runs until Ctrl-C; respawn after SIGKILLs is driven by tests/test_realtime_stack.py"),
    "export ROS_DOMAIN_ID=7": Skip("settings for two computers; tests/test_netns.py runs them across network namespaces"),
    "export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST": Skip("as above: tests/test_netns.py"),
    "export ROS_STATIC_PEERS=192.168.1.20": Skip("as above: tests/test_netns.py, with the namespaces' own addresses"),
    "cd ros_ws && colcon build --symlink-install": Skip("tests/test_colcon_build.py runs it into a temporary folder"),
    "docker build -f docker/Dockerfile -t bionic-dog .": Skip("no Docker engine here; tests/test_docker_lint.py lints it"),
    "docker run --rm -it bionic-dog": Skip("no Docker engine here"),
    # docs/velocity_commands.md
    "ros_ws/run_dog.sh --command": Skip("runs until Ctrl-C; tests/test_ros_multiprocess.py starts it, checks that it runs "
                                        "the shipped command DQN and stops it"),
    'ros2 topic pub -r 10 /dog/cmd_vel geometry_msgs/msg/Twist "{linear: {x: 0.6}, angular: {z: 0.0}}"':
        Skip(NEEDS_A_RUNNING_DOG),
    "dog-train --task command --seed 0 --out runs/CMD":
        Run(f"{{bin}}/dog-train --task command --episodes 2 --seed 0 --out {{tmp}}/CMD {TRAIN_SHORT}", "train_command"),
    "dog-eval --policy runs/CMD/policy.safetensors --commands fixed --episodes 20":
        Run("{bin}/dog-eval --policy {tmp}/CMD/policy.safetensors --commands fixed --episodes 1", "eval_commands"),
    "dog-eval --policy runs/CMD/policy.safetensors --commands random --episodes 20 --json":
        Run("{bin}/dog-eval --policy {tmp}/CMD/policy.safetensors --commands random --episodes 1 --episode-s 2 --json",
            "eval_commands_json"),
    ".venv/bin/python bench/probes/probe_turning.py": Skip("a probe of about 2 minutes; its figures are in "
                                                          "bench/results/turning.md"),
    "ros_ws/run_dog.sh --command --policy steering_bound": Skip(
        "runs until Ctrl-C; steering_bound's resolution is tests/test_command.py, the map over DDS tests/test_ros_command.py"),
    "dog-patrol": Skip("needs a running dog; tests/test_patrol.py drives the node with odom published over DDS"),
    "dog-eval --policy command --commands fixed --episodes 20":
        Run("{bin}/dog-eval --policy command --commands fixed --episodes 1", "eval_commands"),
    "dog-train --task command --turn-gait bound --seed 2 --episodes 1600 --out runs/C3":
        Run(f"{{bin}}/dog-train --task command --turn-gait bound --episodes 2 --seed 2 --out {{tmp}}/C3 {TRAIN_SHORT}",
            "train_command_bound"),
    "python -m dog_learning.ship runs/C3 --command --seed 1 --episodes 10": Skip(
        "minutes of evaluation; tests/test_ship.py runs --command's selection rule on a run folder"),
    ".venv/bin/python bench/probes/probe_patrol.py --policy command --runs 5": Skip(
        "a realtime probe of about 2 minutes a run; its figures (5 runs) are in bench/results/patrol_command.json"),
    "ros_ws/run_dog.sh --patrol 2": Skip("about 2 minutes in realtime: bench/probes/probe_patrol.py runs it; "
                                         "tests/test_ros_multiprocess.py checks its argument"),
    "dog-eval --policy command --commands straight --episodes 20":
        Run("{bin}/dog-eval --policy command --commands straight --episodes 1 --episode-s 3", "eval_commands_straight"),
    ".venv/bin/python bench/probes/probe_patrol_sim.py": Skip(
        "about 4 minutes; its figures are in bench/results/patrol_sim.json"),
    # docs/terrain.md
    "dog-eval --terrain bumps --terrain-difficulty 0.5 --episodes 20": Skip(
        "the episodes of one --matrix cell, whose command runs here; terrain itself is tests/test_terrain.py"),
    "dog-eval --randomize --push --episodes 20": Skip("the flat randomized + pushes cell of the --matrix command below"),
    "dog-eval --matrix --episodes 20 --seed 0":
        Run("{bin}/dog-eval --matrix --episodes 1 --episode-s 0.3 --seed 0 --matrix-terrains flat steps", "matrix"),
    "dog-video --terrain steps --out steps.gif": Skip("renders offscreen as the dog-video command above, which runs here"),
    "ros_ws/run_dog.sh --terrain bumps:0.5 --policy robust": Skip("runs until Ctrl-C; the sim on rough ground over DDS is the bumps "
                                                  "case of the lockstep parity test (tests/test_ros_nodes.py)"),
    "python -m dog_learning.ship runs/robust_s0 --robust --seed 1 --episodes 5": Skip(
        "validates every snapshot of an 800-episode run (about 3 min); the rule is tests/test_ship.py"),
    "dog-train --gait walk --terrain mixed --randomize all --curriculum --num-envs 2 --episodes 800 --seed 0 --checkpoint-every 100 --out runs/robust_s0":
        Run(f"{{bin}}/dog-train --gait walk --terrain mixed --randomize all --curriculum --episodes 2 --seed 0 "
            f"--out {{tmp}}/ROBUST {TRAIN_SHORT}", "train_robust"),
    "dog-train --gait walk --phase-rates 0.75 1.0 1.5 --roll-reflex-m-per-rad 0.3 --terrain mixed --randomize all --curriculum --num-envs 2 --episodes 800 --seed 0 --checkpoint-every 100 --out runs/robust_slow":
        Run(f"{{bin}}/dog-train --gait walk --phase-rates 0.75 1.0 1.5 --roll-reflex-m-per-rad 0.3 --terrain mixed "
            f"--randomize all --curriculum --episodes 2 --seed 0 --out {{tmp}}/SLOW {TRAIN_SHORT}", "train_careful"),
    "python -m dog_learning.ship runs/robust_slow --robust --min-speed-mps 0.35 --seed 1 --episodes 5 --dest careful": Skip(
        "validates every snapshot of an 800-episode run (about 4 min); the rule and --dest careful are tests/test_ship.py"),
    "ros_ws/run_dog.sh --terrain steps --policy careful": Skip(
        "runs until Ctrl-C; the phase_stride roll reflex over DDS is tests/test_ros_nodes.py, careful's resolution "
        "tests/test_terrain.py"),
    # docs/recording_and_viewing.md
    "dog-urdf -o bionic_dog.urdf": Run("{bin}/dog-urdf -o {tmp}/bionic_dog.urdf", "urdf"),
    "dog-record --output runs/walk1": Skip(
        "records until Ctrl-C; tests/test_bag.py records the running nodes, stops the recorder with Ctrl-C and reads "
        "the bag back"),
    "dog-record --output runs/walk2 --max-duration-s 60 --topics /dog/joint_states /dog/reward /clock": Skip(
        "needs the demo running; tests/test_record_soak.py records 60 s of it (make soak), tests/test_bag.py the limits"),
    "dog-play runs/walk1": Skip(NEEDS_A_BAG),
    "dog-play runs/walk1 --rate 2 --loop": Skip(NEEDS_A_BAG + " at rate 2 in a loop"),
    "dog-play runs/walk1 --clock-hz 100 --topics /dog/odom /dog/joint_states": Skip(NEEDS_A_BAG + " with --clock-hz"),
    "dog-report --bag runs/walk1": Skip("needs a recorded bag; tests/test_bag_report.py writes one from an env episode "
                                        "and reports it"),
    "dog-report --bag runs/walk1 --episode 0 --out figs": Skip("as above: tests/test_bag_report.py, episode by episode"),
    "dog-view": Skip("serves until Ctrl-C; tests/test_viewer.py connects a WebSocket client to it beside the nodes"),
    "dog-export --out policy.onnx": Run("{bin}/dog-export --out {tmp}/policy.onnx", "export"),
    "dog-eval --policy policy.onnx --episodes 20": Run("{bin}/dog-eval --policy {tmp}/policy.onnx --episodes 1 --episode-s 0.5",
                                                       "eval_onnx"),
    "dog-export --policy runs/NAME/policy.safetensors --out deploy/walk.onnx": Skip(
        "the export above with a run's policy file; tests/test_onnx_export.py exports the shipped and a dueling network"),
    "ros_ws/run_dog.sh --policy $PWD/policy.onnx": Skip(
        "runs until Ctrl-C; tests/test_onnx_export.py drives the decision node with an ONNX file over DDS"),
    "python: import numpy as np, onnxruntime": Run("python-block", "onnx_block"),
    # docs/parameters.md
    "python: from dog_common.params import markdown_table": Run("python-block", "parameters_block"),
    # docs/adding_a_robot.md
    "dog-urdf --robot path/to/spec.yaml -o my_robot.urdf": Skip(USERS_ROBOT),
    "dog-train --robot path/to/spec.yaml --preset tuned --episodes 400 --seed 0 --out runs/MY_ROBOT": Skip(USERS_ROBOT),
    "dog-eval --robot path/to/spec.yaml --policy runs/MY_ROBOT/policy.safetensors --episodes 20": Skip(USERS_ROBOT),
    # docs/adding_an_action_set.md
    "python: class HoldStanceActions(ActionSet):": Skip(
        "an outline of the members an action set provides, not a set to register; the registered sets are "
        "tests/test_actions.py's"),
}


def test_doc_commands_are_found():
    commands = doc_commands("```bash\nmake x    # a comment\n\n# only a comment\ndog-eval  --a  b\n```\n"
                               "```python\nimport os\nos.getcwd()\n```\n```\nnot a block we read\n```\n")
    assert commands == ["make x", "dog-eval --a b", "python: import os"]


def test_every_doc_command_is_run_or_skipped():
    found = all_doc_commands()
    unmapped = [f"{c} ({', '.join(found[c])})" for c in found if c not in COMMANDS]
    stale = [c for c in COMMANDS if c not in found]
    assert not unmapped, f"doc commands neither run nor skipped (add them to COMMANDS): {unmapped}"
    assert not stale, f"COMMANDS entries no longer in any doc: {stale}"
    assert all(s.reason for s in COMMANDS.values() if isinstance(s, Skip))


def test_the_docs_read_include_readme_and_every_docs_file():
    names = [str(p.relative_to(ROOT)) for p in doc_files()]
    assert names[0] == "README.md" and "docs/testing.md" in names and "docs/parameters.md" in names
    assert set(names[1:]) == {f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md")}


# --------------------------------------------------------------------- running them
@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """A folder for the runs, and the results of the commands run so far (later commands use earlier runs)."""
    return {"tmp": tmp_path_factory.mktemp("readme"), "results": {}}


def _run(command: str, workdir) -> subprocess.CompletedProcess:
    spec = COMMANDS[command]
    tmp = workdir["tmp"]
    shell = spec.shell.format(bin=BIN, run=tmp / "NAME", tmp=tmp, root=ROOT)
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "osmesa"), OMP_NUM_THREADS="1")
    return subprocess.run(shell, shell=True, cwd=tmp, env=env, capture_output=True, text=True, timeout=180)


RUN_ORDER = [c for c, s in COMMANDS.items() if isinstance(s, Run) and s.shell != "python-block"]


def _result(command: str, workdir) -> subprocess.CompletedProcess:
    """The result of a command of RUN_ORDER, running it and the ones before it (whose runs it may use) first."""
    for earlier in RUN_ORDER[:RUN_ORDER.index(command) + 1]:
        if earlier not in workdir["results"]:
            workdir["results"][earlier] = _run(earlier, workdir)
    return workdir["results"][command]


@pytest.mark.parametrize("command", RUN_ORDER)
def test_doc_command_runs(command, workdir):
    CHECKS[COMMANDS[command].check](_result(command, workdir), workdir["tmp"])


def _ok(result):
    assert result.returncode == 0, f"exit {result.returncode}\n{result.stdout[-2000:]}\n{result.stderr[-2000:]}"


def check_activate(result, tmp):
    _ok(result)
    found = result.stdout.split()
    assert found[0].endswith(".venv/bin/ros2") and found[1].endswith(".venv/bin/dog-train")


def check_train(result, tmp):
    from dog_learning.train import read_metrics

    _ok(result)
    run = tmp / "NAME"
    assert "preset 'tuned'" in result.stdout
    for name in ("config.json", "metrics.csv", "checkpoints/ckpt_000001.safetensors", "policies/policy_ep000001.safetensors"):
        assert (run / name).is_file(), name
    assert list(read_metrics(run / "metrics.csv")["episode"]) == [0.0], "stopped after one episode, as if killed"
    assert not (run / "checkpoints/ckpt_000002.safetensors").exists()


def check_resume(result, tmp):
    from dog_learning import checkpoint as ckpt
    from dog_learning.train import read_metrics

    _ok(result)
    run = tmp / "NAME"
    assert "resumed from" in result.stdout and "ckpt_000001" in result.stdout
    assert list(read_metrics(run / "metrics.csv")["episode"]) == [0.0, 1.0]
    assert ckpt.latest_valid_checkpoint(run / "checkpoints").name == "ckpt_000002.safetensors"
    assert ckpt.load_policy(run / "policy.safetensors").contract.preset == "tuned"
    assert json.loads((run / "summary.json").read_text())


def check_eval_json(result, tmp):
    _ok(result)
    data = json.loads(result.stdout[result.stdout.index("{"):])
    assert data["config"]["push"] and data["config"]["episodes"] == 1 and data["config"]["seed"] == 0
    (policy, got), = data["results"].items()
    assert policy.endswith("NAME/policy.safetensors")
    assert got["dqn"]["episodes"] == 1 and got["trot"]["episodes"] == 1
    assert np.isfinite(got["dqn"]["forward_speed_mps"])


def check_train_command(result, tmp):
    from dog_learning import checkpoint as ckpt

    _ok(result)
    contract = ckpt.load_policy(tmp / "CMD" / "policy.safetensors").contract
    assert (contract.task, contract.action_set, contract.observation, contract.n_actions) == ("command", "steering",
                                                                                             "command", 9)


def check_train_command_bound(result, tmp):
    from dog_learning import checkpoint as ckpt

    _ok(result)
    contract = ckpt.load_policy(tmp / "C3" / "policy.safetensors").contract
    assert contract.task == "command" and contract.steering["turn_gait"] == "bound"


def test_shipped_command_policy():
    from dog_learning import checkpoint as ckpt

    from dqn_decision.actions import LEGACY_STEERING, SteeringConfig

    policy = ckpt.load_policy(ckpt.named_policy_path("command"))
    assert policy.contract.task == "command" and policy.contract.steering["turn_gait"] == "bound"
    assert ckpt.env_config_for(policy.contract).steering == SteeringConfig(turn_gait="bound"), "trained with the reflexes"
    assert set(LEGACY_STEERING) <= set(policy.contract.steering)


def check_eval_commands(result, tmp):
    _ok(result)
    assert "DQN: falls" in result.stdout and "command map: falls" in result.stdout
    for label in ("segment", "straight 0.3", "drift/10m", "stop s"):  # a 2-episode policy may fall before the stop
        assert label in result.stdout, label


def check_eval_commands_straight(result, tmp):
    _ok(result)
    assert "straight 1.0" in result.stdout and "roll p95" in result.stdout and "pitch p95" in result.stdout
    assert result.stdout.count("straight 1.0     1.00  +0.00") == 2, "the DQN and the map, at 1.0 m/s"


def check_eval_commands_json(result, tmp):
    _ok(result)
    text = result.stdout[result.stdout.index("{"):]
    data = json.loads(text, parse_constant=lambda c: pytest.fail(f"not JSON: {c}"))
    (_, got), = data["results"].items()
    assert got["dqn"]["episodes"] == 1 and np.isfinite(got["dqn"]["speed_rmse_mps"])
    assert len(got["dqn"]["trace_first_episode"]) == 40


def check_eval_run(result, tmp):
    _ok(result)
    for name in ("policy_ep000001", "policy_ep000002", "policy.safetensors"):
        assert name in result.stdout, name


def check_report(result, tmp):
    _ok(result)
    out = tmp / "NAME" / "report"
    for name in ("loss.png", "reward.png", "displacement.png", "height.png", "foot_trajectory.png", "attitude.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert "| loss settles (episode) |" in (out / "summary.md").read_text()
    assert f"figures in {out}" in result.stdout


def check_video(result, tmp):
    if result.returncode != 0 and re.search(r"OSMesa|GL|EGL|gladLoadGL", result.stderr):
        pytest.skip(f"offscreen rendering unavailable: {result.stderr.strip().splitlines()[-1]}")
    _ok(result)
    assert (tmp / "gait.gif").read_bytes()[:6] == b"GIF89a"


def check_matrix(result, tmp):
    _ok(result)
    rows = [line for line in result.stdout.splitlines() if line.startswith("| flat") or line.startswith("| steps")]
    assert [r.split("|")[1].strip() for r in rows] == ["flat nominal", "flat randomized", "flat randomized + 50 N pushes",
                                                         "steps ×1 nominal", "steps ×1 randomized"]
    assert all(r.split("|")[2].strip().endswith("/1") for r in rows)


def check_train_robust(result, tmp):
    _ok(result)
    train = json.loads((tmp / "ROBUST" / "config.json").read_text())["train"]
    assert (train["gait"], train["terrain"], train["randomize"], train["curriculum"]) == ("walk", "mixed", ["all"], True)
    assert json.loads((tmp / "ROBUST" / "summary.json").read_text())["curriculum_level"] is not None


def check_train_careful(result, tmp):
    _ok(result)
    contract = json.loads((tmp / "SLOW" / "config.json").read_text())["contract"]
    assert contract["actions"]["phase_rates"] == [0.75, 1.0, 1.5] and contract["actions"]["roll_gain_m_per_rad"] == 0.3
    assert contract["trot"]["gait"] == "walk"


def check_urdf(result, tmp):
    _ok(result)
    text = (tmp / "bionic_dog.urdf").read_text()
    assert '<robot name="bionic_dog">' in text and text.count('type="revolute"') == 12


def check_export(result, tmp):
    _ok(result)
    assert (tmp / "policy.onnx").is_file()
    contract = json.loads((tmp / "policy.contract.json").read_text())
    assert contract["input"]["shape"] == ["batch", 56] and contract["output"]["shape"] == ["batch", 12]


def check_eval_onnx(result, tmp):
    _ok(result)
    assert "policy.onnx (1 episodes" in result.stdout and "open-loop trot" in result.stdout


CHECKS = {name[len("check_"):]: f for name, f in dict(globals()).items() if name.startswith("check_")}


# --------------------------------------------------------------------- the python blocks
def _python_block(first_line: str) -> str:
    for path in doc_files():
        for body in re.findall(r"```python\n(.*?)```", path.read_text(), re.S):
            if body.strip().splitlines()[0] == first_line:
                return body
    raise AssertionError(f"no python block starting {first_line!r}")


def test_gymnasium_block_runs():
    assert COMMANDS["python: import gymnasium as gym"].check == "gym_block"
    scope: dict = {}
    exec(_python_block("import gymnasium as gym"), scope)
    assert scope["obs"].shape == (56,)
    assert {"r_forward", "r_roll", "r_pitch", "r_step", "r_total"} <= set(scope["info"])
    assert scope["reward"] == pytest.approx(scope["info"]["r_total"])
    scope["env"].close()


def test_api_block_runs(tmp_path):
    """The API block with its placeholders bound to small real values."""
    from dog_learning import checkpoint as ckpt
    from dog_learning.env import EnvConfig

    assert COMMANDS["python: from dqn_decision.contract import PolicyContractError, policy_contract"].check == "api_block"
    env_config = EnvConfig(observation="extended")
    scope = {"path_or_None": None, "env_config": env_config, "preset_name_or_None": None,
             "obs": np.zeros(56, dtype=np.float32), "obs_size": 56, "n_actions": 12, "reward": 0.3,
             "next_obs": np.zeros(56, dtype=np.float32), "terminated": False, "truncated": True,
             "path": tmp_path / "p.safetensors", "contract": ckpt.policy_contract(env_config, "tuned"), "folder": tmp_path}
    exec(_python_block("from dqn_decision.contract import PolicyContractError, policy_contract"), scope)
    assert 0 <= scope["action"] < 12 and scope["action"] == scope["policy"](scope["obs"])
    assert (tmp_path / "p.safetensors").is_file() and ckpt.load_policy(tmp_path / "p.safetensors")


def test_onnx_block_runs(workdir, monkeypatch):
    """The onnxruntime block, beside the policy.onnx that dog-export wrote."""
    assert COMMANDS["python: import numpy as np, onnxruntime"].check == "onnx_block"
    check_export(_result("dog-export --out policy.onnx", workdir), workdir["tmp"])
    monkeypatch.chdir(workdir["tmp"])
    scope: dict = {}
    exec(_python_block("import numpy as np, onnxruntime"), scope)
    assert scope["q"].shape == (1, 12) and 0 <= scope["action"] < 12


def test_parameters_block_prints_the_table_of_docs_parameters_md():
    assert COMMANDS["python: from dog_common.params import markdown_table"].check == "parameters_block"
    out = io.StringIO()
    with redirect_stdout(out):
        exec(_python_block("from dog_common.params import markdown_table"), {})
    assert f"## sim_bridge\n\n{out.getvalue()}" in (ROOT / "docs" / "parameters.md").read_text()


# --------------------------------------------------------------------- the README's layout table
PACKAGES = ("dog_common", "sim_bridge", "joint_executor", "dog_tools", "dqn_decision", "dog_learning")


def readme_layout_modules() -> set[str]:
    """The modules the README's layout table lists, as PACKAGE/PATH (a row without a package is its package's)."""
    listed, package = set(), None
    for line in (ROOT / "README.md").read_text().splitlines():
        row = re.match(r"^\| (?:`([a-z_]+)/` \([^)]*\))? ?\| `([^`]+)` \|", line)
        if row:
            package = row.group(1) or package
            listed.add(f"{package}/{row.group(2)}")
    return listed


def test_readme_layout_table_lists_every_module():
    listed = readme_layout_modules()
    modules = {f"{p}/{f.relative_to(ROOT / p / p).as_posix()}" for p in PACKAGES for f in (ROOT / p / p).rglob("*.py")
               if f.name != "__init__.py" or f.parent != ROOT / p / p}
    missing = sorted(m for m in modules if m not in listed and f"{m.rsplit('/', 1)[0]}/" not in listed)
    assert not missing, f"modules the README's layout table does not list: {missing}"
    gone = sorted(m for m in listed if not (ROOT / m.split("/", 1)[0] / m.split("/", 1)[0] / m.split("/", 1)[1]).exists())
    assert not gone, f"the README's layout table lists what is not there: {gone}"
    assert {m.split("/")[0] for m in listed} == set(PACKAGES)


# --------------------------------------------------------------------- links between the docs
def _heading_anchors(text: str) -> set[str]:
    """GitHub's anchors of a markdown file's headings (lower case, punctuation dropped, spaces as hyphens)."""
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-") for h in re.findall(r"^#+ (.*)$", text, re.M)}


def test_every_link_between_the_docs_resolves():
    broken = []
    for path in doc_files():
        for target in re.findall(r"\]\(([^)\s]+)\)", path.read_text()):
            if re.match(r"\w+://", target):
                continue
            name, _, anchor = target.partition("#")
            linked = (path.parent / name).resolve() if name else path
            if not linked.exists():
                broken.append(f"{path.relative_to(ROOT)}: {target} (no such file)")
            elif anchor and anchor not in _heading_anchors(linked.read_text()):
                broken.append(f"{path.relative_to(ROOT)}: {target} (no such heading)")
    assert not broken, broken
