"""Decision node start-up: wall and CPU time to its first joint targets, resident memory, and the modules it imported.

Each run starts `python -m dqn_decision.node --ros-args -p policy:=POLICY` (through tests/modules_on_signal.py) with
the package folders of --tree on PYTHONPATH, in a DDS domain of this bench's own (localhost discovery). A probe in this
process sends one stance state (imu, then joint_states, at step 0) every 20 ms until the node's first joint_targets
arrive; then the node's /proc status is read and it is asked (SIGUSR1) for its sys.modules. Each --label's figures
are kept in bench/results/node_startup.json beside the others'. Run:
.venv/bin/python bench/bench_node_startup.py [--tree PATH [--label NAME]]... [--runs 5] [--policy shipped]
e.g. --tree ../old --label before --tree . --label after, with ../old a checkout of b489717 (three packages; the learning code in dqn_decision):
the two trees' runs take turns, so that both see the same load. With no --tree: this checkout, as after.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from modules_on_signal import OURS as PACKAGES, WRAPPER, StanceProbe, read_dump  # noqa: E402

RESULTS = ROOT / "bench" / "results"
WATCHED = ("gymnasium", "torch", "torch.optim", "torch._dynamo", "onnxruntime", "mujoco", "matplotlib")
LEARNING = re.compile(r"^dog_learning(\.|$)|^dqn_decision\.(env|vector|agent|train|curriculum|evaluate|matrix|"
                      r"command_eval|metrics|report|figures|bag_report|video|ship|export|demo)$")
"""The learning code's modules: dog_learning, and their names in dqn_decision at b489717 (three packages)."""
READY_LINE = re.compile(r"\[INFO\] \[(\d+\.\d+)\] \[[^]]*dqn_decision\]: (run|train) mode, ")
"""The node's log line at the end of its construction; its stamp is the wall clock's (its output may be buffered)."""
CLK_TCK = os.sysconf("SC_CLK_TCK")


def tree_env(tree: Path, domain_id: int, modules_out: Path) -> dict:
    """This process's environment with only the tree's package folders on PYTHONPATH."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(str(tree / p) for p in PACKAGES if (tree / p / p / "__init__.py").is_file())
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1",
               MUJOCO_GL=env.get("MUJOCO_GL", "osmesa"), DOG_MODULES_OUT=str(modules_out))
    env.pop("COVERAGE_PROCESS_START", None)
    return env


def proc_status(pid: int) -> dict:
    """VmRSS and VmHWM (MiB), and user+system CPU seconds, of a live process."""
    fields = dict(line.split(":", 1) for line in Path(f"/proc/{pid}/status").read_text().splitlines() if ":" in line)
    # /proc/PID/stat: the command name may hold spaces; the fields after its closing parenthesis are fixed.
    stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return {"vm_rss_mib": int(fields["VmRSS"].split()[0]) / 1024, "vm_hwm_mib": int(fields["VmHWM"].split()[0]) / 1024,
            "cpu_s": (int(stat[11]) + int(stat[12])) / CLK_TCK}


def stop(proc: subprocess.Popen) -> int | None:
    """Ctrl-C, then SIGKILL of its process group if it has not exited within 10 s; its exit status."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            return proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=10)
    return proc.returncode


def import_times(tree: Path, tmp: Path, statement: str) -> dict[str, int]:
    """`python -X importtime -c STATEMENT`: each module it imported and the microseconds its import took."""
    err = subprocess.run([sys.executable, "-X", "importtime", "-c", statement], env=tree_env(tree, 0, tmp / "unused"),
                         cwd=tmp, capture_output=True, text=True, check=True, timeout=120).stderr
    out = {}
    for line in err.splitlines():
        parts = line.split("|")
        if len(parts) == 3 and parts[1].strip().isdigit():
            out[parts[2].strip()] = int(parts[1])
    return out


def import_cost(tree: Path, tmp: Path) -> dict:
    """The seconds `import dqn_decision.node` takes, and the heaviest third-party packages it imports."""
    at_start = import_times(tree, tmp, "pass")
    times = {name: us for name, us in import_times(tree, tmp, "import dqn_decision.node").items()
             if name not in at_start}
    by_package = {}
    for name, us in times.items():
        top = name.split(".")[0]
        if top not in PACKAGES:
            by_package[top] = max(by_package.get(top, 0), us)
    heaviest = sorted(by_package.items(), key=lambda kv: -kv[1])[:5]
    return {"import_s": times["dqn_decision.node"] / 1e6, "heaviest_imports": {k: v / 1e6 for k, v in heaviest}}


def one_run(context, tree: Path, domain_id: int, index: int, policy: str, timeout_s: float, tmp: Path) -> dict:
    modules_out = tmp / f"modules_{index}.json"
    log_path = tmp / f"node_{index}.log"
    namespace = f"startup_{os.getpid()}_{index}"
    probe = StanceProbe(context, namespace)
    args = [sys.executable, str(WRAPPER), "dqn_decision.node", "--ros-args", "-r", f"__ns:=/{namespace}",
            "-p", f"policy:={policy}"]
    with open(log_path, "w") as log:
        t0, t0_wall = time.perf_counter(), time.time()
        proc = subprocess.Popen(args, env=tree_env(tree, domain_id, modules_out), stdout=log, stderr=subprocess.STDOUT,
                                cwd=tmp, start_new_session=True)
        try:
            if not probe.send_until_targets(proc, timeout_s):
                raise RuntimeError(f"run {index}: no joint_targets within {timeout_s} s (exit {proc.poll()}):\n"
                                   + log_path.read_text()[-3000:])
            first_targets_s = probe.first_targets - t0
            status = proc_status(proc.pid)
            proc.send_signal(signal.SIGUSR1)
            dump = read_dump(modules_out, 10.0)
            if dump is None:
                raise RuntimeError(f"run {index}: the node wrote no module list")
        finally:
            code = stop(proc)
            probe.close()
    text = log_path.read_text()
    ready = READY_LINE.search(text)
    modules = dump["modules"]
    stray = sorted(n for n, f in dump["files"].items() if f and not Path(f).resolve().is_relative_to(tree.resolve()))
    if stray:
        raise RuntimeError(f"run {index}: modules of ours loaded from outside {tree}: {stray[:5]}")
    return {**import_cost(tree, tmp), "ready_log_s": float(ready.group(1)) - t0_wall if ready else None,
            "first_targets_s": first_targets_s,
            **status, "exit_code": code, "module_count": len(modules),
            "ours": sorted(n for n in modules if n.split(".")[0] in PACKAGES),
            "watched": {name: name in modules for name in WATCHED},
            "learning_modules": sorted(n for n in modules if LEARNING.search(n)),
            "log_tail": text[-400:] if code not in (0, None) else ""}


def summary(runs: list[dict]) -> dict:
    out = {}
    for key in ("import_s", "ready_log_s", "first_targets_s", "cpu_s", "vm_rss_mib", "vm_hwm_mib", "module_count"):
        values = [r[key] for r in runs if r[key] is not None]
        out[key] = {"median": statistics.median(values), "min": min(values), "max": max(values)}
    last = runs[-1]
    out["heaviest_imports"] = last["heaviest_imports"]
    out["watched"] = last["watched"]
    out["learning_modules"] = last["learning_modules"]
    out["our_module_count"] = len(last["ours"])
    return out


def git_head(tree: Path) -> str:
    try:
        return subprocess.run(["git", "-C", str(tree), "log", "-1", "--format=%h"], capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return ""


def markdown(results: dict) -> str:
    labels = list(results["trees"])
    trees = results["trees"]
    lines = ["# Decision node start-up (`python bench/bench_node_startup.py`)", "",
             f"{results['machine']['cpus']} CPUs shared with other work, {results['machine']['platform']}, Python "
             f"{results['machine']['python']}. `python -m dqn_decision.node --ros-args -p policy:=POLICY`, alone in a "
             "DDS domain of its own (localhost discovery); from its spawn a probe sends a stance state every 20 ms. "
             "Ready log line: the node's log line at the end of its construction (imports, parameters, policy "
             "loaded). First joint_targets: its first decision reaching the probe, which adds the two participants' "
             "DDS discovery: here either next to nothing or a couple of seconds, in either tree, so the ready line, "
             "the import and the CPU time are the figures to compare. CPU time, memory and modules: the node's "
             "process at that moment. Medians (min-max) over the runs.", ""]
    for label in labels:
        t = trees[label]
        turns = f" taking turns with {', '.join(t['taking_turns_with'])}'s" if t.get("taking_turns_with") else ""
        lines.append(f"- {label}: `{t['tree']}` at {t['commit'] or '?'}; policy {t['policy']}, {t['runs']} runs"
                     f"{turns}, MUJOCO_GL={t.get('mujoco_gl', '?')}, load (1 min) {t['load_1min']:.2f} at the start")
    lines += ["", "| | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]

    def cell(label, key, fmt):
        s = trees[label]["summary"][key]
        return f"{s['median']:{fmt}} ({s['min']:{fmt}}-{s['max']:{fmt}})"

    rows = [("`import dqn_decision.node` alone, -X importtime (s)", "import_s", ".2f"),
            ("spawn to its ready log line (s)", "ready_log_s", ".2f"),
            ("spawn to its first joint_targets (s)", "first_targets_s", ".2f"),
            ("CPU time by then (s)", "cpu_s", ".2f"),
            ("resident memory then, VmRSS (MiB)", "vm_rss_mib", ".0f"),
            ("peak resident memory, VmHWM (MiB)", "vm_hwm_mib", ".0f"),
            ("modules in sys.modules", "module_count", ".0f")]
    for title, key, fmt in rows:
        lines.append(f"| {title} | " + " | ".join(cell(label, key, fmt) for label in labels) + " |")
    lines.append("| heaviest imports of `import dqn_decision.node` (s, last run) | " + " | ".join(
        ", ".join(f"{k} {v:.2f}" for k, v in trees[label]["summary"]["heaviest_imports"].items()) for label in labels)
        + " |")
    lines.append("| modules of our packages | " + " | ".join(str(trees[label]["summary"]["our_module_count"])
                                                           for label in labels) + " |")
    for name in WATCHED:
        lines.append(f"| `{name}` imported | " + " | ".join("yes" if trees[label]["summary"]["watched"][name] else "no"
                                                       for label in labels) + " |")
    lines.append("| learning modules imported | " + " | ".join(
        ", ".join(f"`{m}`" for m in trees[label]["summary"]["learning_modules"]) or "none" for label in labels) + " |")
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", type=Path, action="append", default=[],
                        help="a checkout whose packages the node is run from (this one if none; several: their runs "
                             "take turns)")
    parser.add_argument("--label", action="append", default=[],
                        help="each --tree's name in the results (default: after for this checkout, before for another)")
    parser.add_argument("--runs", type=int, default=5, help="per tree")
    parser.add_argument("--policy", default="shipped")
    parser.add_argument("--timeout-s", type=float, default=60.0, help="per run, to the first joint_targets")
    args = parser.parse_args()
    trees = [t.resolve() for t in args.tree] or [ROOT]
    if len(args.label) > len(trees):
        parser.error("more --label than --tree")
    labels = args.label + [("after" if t == ROOT else "before") for t in trees[len(args.label):]]
    if len(set(labels)) < len(labels):
        parser.error(f"two trees with one label: {labels}")
    for tree in trees:
        if not (tree / "dqn_decision" / "dqn_decision" / "node.py").is_file():
            parser.error(f"{tree} holds no dqn_decision/dqn_decision/node.py")

    import rclpy

    domain_id = 101 + os.getpid() % 100
    load = os.getloadavg()[0]
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    runs = {label: [] for label in labels}
    try:
        with tempfile.TemporaryDirectory(prefix="bench_node_startup_") as tmp:
            for i in range(args.runs):
                for tree, label in zip(trees, labels):
                    run = one_run(context, tree, domain_id, len(labels) * i + labels.index(label), args.policy,
                                  args.timeout_s, Path(tmp))
                    ready_s = run["ready_log_s"] if run["ready_log_s"] is not None else float("nan")
                    print(f"{label} run {i}: import {run['import_s']:.2f} s, ready log {ready_s:.2f} s, first targets "
                          f"{run['first_targets_s']:.2f} s, CPU {run['cpu_s']:.2f} s, "
                          f"VmRSS {run['vm_rss_mib']:.0f} MiB, VmHWM {run['vm_hwm_mib']:.0f} MiB, "
                          f"{run['module_count']} modules, exit {run['exit_code']}", flush=True)
                    runs[label].append(run)
    finally:
        rclpy.try_shutdown(context=context)
    path = RESULTS / "node_startup.json"
    results = json.loads(path.read_text()) if path.exists() else {"trees": {}}
    results["machine"] = {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform()}
    for tree, label in zip(trees, labels):
        results["trees"][label] = {"tree": str(tree), "commit": git_head(tree), "policy": args.policy,
                                   "runs": args.runs, "taking_turns_with": [x for x in labels if x != label],
                                   "load_1min": load, "mujoco_gl": os.environ.get("MUJOCO_GL", "osmesa"),
                                   "summary": summary(runs[label]), "per_run": runs[label]}
    # "before" first, then the rest in the order they were first written.
    results["trees"] = dict(sorted(results["trees"].items(), key=lambda kv: kv[0] != "before"))
    RESULTS.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=2) + "\n")
    (RESULTS / "node_startup.md").write_text(markdown(results))
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
