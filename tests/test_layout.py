"""The import graph's rules: floors, no cycles, ROS only in node modules, no learning code in the decision runtime."""

from __future__ import annotations

import ast
import os
import signal
import subprocess
import sys
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FLOORS = {"dog_common": 0, "sim_bridge": 1, "joint_executor": 1, "dog_tools": 1, "dqn_decision": 2, "dog_learning": 3}
"""Our packages and their floors: a module imports only from its own floor or below."""
MAY_IMPORT = {
    "dog_common": set(),
    "sim_bridge": {"dog_common"},
    "joint_executor": {"dog_common"},
    "dog_tools": {"dog_common"},
    "dqn_decision": {"dog_common", "sim_bridge", "joint_executor"},
    "dog_learning": set(FLOORS),
}
"""The other packages of ours that each package's modules may import: only from floors below, and the decision
runtime not the tools."""
NOT_IN_DECISION = ("gymnasium", "torch.optim", "dog_learning")
"""What the decision runtime, and everything of ours it imports, does not import: a robot's computer loads no training
code."""
ROS_SHARED = {"dog_common.ros_common"}
"""The one module besides the node modules (node.py, *_node.py) that imports ROS: the helpers every node shares."""
ROS_PACKAGES = {"rclpy", "rosbag2_py", "rosidl_runtime_py", "tf2_ros", "message_filters", "launch", "launch_ros"}


def is_ros(name: str) -> bool:
    top = name.split(".")[0]
    return top in ROS_PACKAGES or top.endswith(("_msgs", "_srvs", "_interfaces"))


def is_node_module(module: str) -> bool:
    leaf = module.rsplit(".", 1)[-1]
    return leaf == "node" or leaf.endswith("_node")


def within(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


@dataclass(frozen=True)
class Import:
    module: str
    """The importing module."""
    names: tuple[str, ...]
    """What it names: `import a.b` names a.b; `from a import b, c` names a, a.b and a.c (each may be a module)."""
    line: int
    in_function: bool

    @property
    def where(self) -> str:
        return f"{self.module} (line {self.line}{', in a function' if self.in_function else ''})"


class ImportGraph:
    """The imports of a set of modules, module level and inside functions alike, and the edges among those modules."""

    def __init__(self, sources: dict[str, tuple[str, bool]]) -> None:
        """`sources`: module name -> (its source, whether it is a package's __init__)."""
        self.modules = set(sources)
        self.imports: list[Import] = []
        for module, (source, is_package) in sorted(sources.items()):
            package = module if is_package else module.rpartition(".")[0]
            self._collect(module, package, ast.parse(source), False)
        self.edges: dict[str, dict[str, int]] = {m: {} for m in self.modules}
        """importer -> {imported module of the set: first line}"""
        for imp in self.imports:
            for target in self._targets(imp):
                if target != imp.module:
                    self.edges[imp.module].setdefault(target, imp.line)

    @classmethod
    def of_packages(cls, root: Path = ROOT, packages=tuple(FLOORS)) -> ImportGraph:
        sources = {}
        for pkg in packages:
            base = root / pkg
            for path in sorted((base / pkg).rglob("*.py")):
                parts = path.relative_to(base).with_suffix("").parts
                is_package = parts[-1] == "__init__"
                sources[".".join(parts[:-1] if is_package else parts)] = (path.read_text(), is_package)
        return cls(sources)

    def _collect(self, module: str, package: str, tree: ast.AST, in_function: bool) -> None:
        for node in ast.iter_child_nodes(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    self.imports.append(Import(module, (alias.name,), node.lineno, in_function))
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    parts = package.split(".")
                    base = ".".join(parts[:len(parts) - node.level + 1])
                    source = f"{base}.{node.module}" if node.module else base
                else:
                    source = node.module
                names = (source, *(f"{source}.{a.name}" for a in node.names if a.name != "*"))
                self.imports.append(Import(module, names, node.lineno, in_function))
            elif (isinstance(node, ast.Attribute) and node.attr == "optim" and isinstance(node.value, ast.Name)
                  and node.value.id == "torch"):
                # torch.optim reached as an attribute of an `import torch`.
                self.imports.append(Import(module, ("torch.optim",), node.lineno, in_function))
            self._collect(module, package, node,
                          in_function or isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)))

    def _targets(self, imp: Import) -> set[str]:
        """The modules of the set an import loads: each name's longest prefix that is one (`from a import b` loads
        a.b where that is a module, else a)."""
        out = set()
        for name in imp.names[1:] or imp.names:
            parts = name.split(".")
            for n in range(len(parts), 0, -1):
                if ".".join(parts[:n]) in self.modules:
                    out.add(".".join(parts[:n]))
                    break
        return out

    def cycles(self) -> list[list[str]]:
        """One shortest cycle through each strongly connected group of two or more modules."""
        index, low, on_stack, stack, groups = {}, {}, set(), [], []

        def connect(v: str) -> None:
            # Tarjan's algorithm, iterative: the package graphs are deep enough for Python's recursion limit to matter.
            work = [(v, iter(sorted(self.edges[v])))]
            index[v] = low[v] = len(index)
            stack.append(v)
            on_stack.add(v)
            while work:
                node, children = work[-1]
                child = next(children, None)
                if child is not None:
                    if child not in index:
                        index[child] = low[child] = len(index)
                        stack.append(child)
                        on_stack.add(child)
                        work.append((child, iter(sorted(self.edges[child]))))
                    elif child in on_stack:
                        low[node] = min(low[node], index[child])
                    continue
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    group = set()
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        group.add(w)
                        if w == node:
                            break
                    if len(group) > 1:
                        groups.append(group)

        for v in sorted(self.modules):
            if v not in index:
                connect(v)
        return [self._shortest_cycle(min(group), group) for group in groups]

    def _shortest_cycle(self, start: str, group: set[str]) -> list[str]:
        parent = {start: None}
        queue = deque([start])
        while queue:
            v = queue.popleft()
            for w in sorted(self.edges[v]):
                if w == start:
                    path = [v]
                    while parent[path[-1]] is not None:
                        path.append(parent[path[-1]])
                    return [*reversed(path), start]
                if w in group and w not in parent:
                    parent[w] = v
                    queue.append(w)
        raise AssertionError(f"no cycle through {start}")

    def describe(self, cycle: list[str]) -> str:
        return " -> ".join(f"{a} (line {self.edges[a][b]})" for a, b in zip(cycle, cycle[1:])) + f" -> {cycle[-1]}"

    def reached_from(self, starts) -> dict[str, list[str]]:
        """Each module of the set that `starts` import, directly or not: the path by which (breadth first)."""
        starts = sorted(starts)
        paths = {s: [s] for s in starts}
        queue = deque(starts)
        while queue:
            v = queue.popleft()
            for w in sorted(self.edges[v]):
                if w not in paths:
                    paths[w] = [*paths[v], w]
                    queue.append(w)
        return paths


def floor_violations(graph: ImportGraph) -> list[str]:
    out = []
    for imp in graph.imports:
        own = imp.module.split(".")[0]
        for name in imp.names[:1]:
            other = name.split(".")[0]
            if other in FLOORS and other != own and other not in MAY_IMPORT[own]:
                allowed = f"only {sorted(MAY_IMPORT[own])}" if MAY_IMPORT[own] else "no other package of ours"
                out.append(f"{imp.where} imports {name}: {own} (floor {FLOORS[own]}) may import "
                           f"{allowed}")
    return out


def ros_violations(graph: ImportGraph) -> list[str]:
    return [f"{imp.where} imports {imp.names[0]}" for imp in graph.imports
            if is_ros(imp.names[0]) and not is_node_module(imp.module) and imp.module not in ROS_SHARED]


def decision_violations(graph: ImportGraph) -> list[str]:
    """Imports of NOT_IN_DECISION by the decision runtime or by any module of ours it imports, with the path there."""
    paths = graph.reached_from(m for m in graph.modules if within(m, "dqn_decision"))
    out = []
    for imp in graph.imports:
        if imp.module not in paths:
            continue
        hit = sorted({f for name in imp.names for f in NOT_IN_DECISION if within(name, f)})
        if hit:
            via = " -> ".join(paths[imp.module][:-1] + [imp.where])
            out.append(f"{via} imports {', '.join(hit)}")
    return out


@pytest.fixture(scope="module")
def graph() -> ImportGraph:
    return ImportGraph.of_packages()


def test_every_package_is_on_a_floor(graph):
    dirs = {p.parent.parent.name for p in ROOT.glob("*/*/__init__.py") if (p.parent.parent / "package.xml").is_file()}
    assert dirs == set(FLOORS), "a package of ours without a floor here, or one gone"
    assert {m.split(".")[0] for m in graph.modules} == set(FLOORS)


def test_no_package_imports_upward(graph):
    found = floor_violations(graph)
    assert found == [], "\n" + "\n".join(found)


def test_no_import_cycles(graph):
    found = [graph.describe(c) for c in graph.cycles()]
    assert found == [], "\n" + "\n".join(found)


def test_ros_only_in_node_modules(graph):
    found = ros_violations(graph)
    assert found == [], "\n" + "\n".join(found)


def test_the_decision_runtime_imports_no_learning_code(graph):
    found = decision_violations(graph)
    assert found == [], "\n" + "\n".join(found)


def test_the_rules_catch_what_they_forbid():
    """Each rule, on a small made-up set of modules that breaks it once."""
    sources = {
        "dog_common": ("", True),
        "dog_common.robot": ("import numpy\n", False),
        "dog_common.params": ("def f():\n    from sim_bridge import physics\n", False),
        "dog_common.ros_common": ("import rclpy\n", False),
        "sim_bridge": ("", True),
        "sim_bridge.physics": ("from dog_common import params\nimport gymnasium as gym\n", False),
        "sim_bridge.reward": ("from sensor_msgs.msg import JointState\n", False),
        "sim_bridge.node": ("import rclpy\nfrom . import reward\n", False),
        "sim_bridge.ros_common": ("from rclpy.node import Node\n", False),
        "dog_tools": ("", True),
        "dog_tools.bag": ("from . import scene\n", False),
        "dog_tools.scene": ("import dog_tools.bag\n", False),
        "dqn_decision": ("", True),
        "dqn_decision.node": ("from sim_bridge import physics\nfrom dog_tools import bag\n", False),
        "dqn_decision.policy": ("import torch\n\ndef opt(p):\n    return torch.optim.Adam(p)\n", False),
        "dqn_decision.train": ("from torch import optim\nfrom dog_learning.env import Env\n", False),
        "dog_learning": ("", True),
        "dog_learning.env": ("import gymnasium\nfrom dqn_decision import node\nfrom dog_tools.bag import read\n",
                             False),
    }
    g = ImportGraph(sources)
    assert floor_violations(g) == [
        "dog_common.params (line 2, in a function) imports sim_bridge: dog_common (floor 0) may import no other "
        "package of ours",
        "dqn_decision.node (line 2) imports dog_tools: dqn_decision (floor 2) may import only "
        "['dog_common', 'joint_executor', 'sim_bridge']",
        "dqn_decision.train (line 2) imports dog_learning.env: dqn_decision (floor 2) may import only "
        "['dog_common', 'joint_executor', 'sim_bridge']"]
    assert [g.describe(c) for c in g.cycles()] == [
        "dog_common.params (line 2) -> sim_bridge.physics (line 1) -> dog_common.params",
        "dog_tools.bag (line 1) -> dog_tools.scene (line 1) -> dog_tools.bag"]
    assert ros_violations(g) == ["sim_bridge.reward (line 1) imports sensor_msgs.msg",
                                 "sim_bridge.ros_common (line 1) imports rclpy.node"]
    assert decision_violations(g) == [
        "dqn_decision.train -> dog_learning.env (line 1) imports gymnasium",
        "dqn_decision.policy (line 4, in a function) imports torch.optim",
        "dqn_decision.train (line 1) imports torch.optim",
        "dqn_decision.train (line 2) imports dog_learning",
        "dqn_decision.node -> sim_bridge.physics (line 2) imports gymnasium"]


def test_a_running_decision_node_has_not_imported_the_learning_code(tmp_path):
    """The node as a robot starts it (its default policy), after its first decision: what its process has imported."""
    import rclpy

    from modules_on_signal import WRAPPER, StanceProbe, read_dump
    from test_ros_harness import isolated_env, unique_namespace

    env, namespace = isolated_env(), unique_namespace()
    env["DOG_MODULES_OUT"] = str(tmp_path / "modules.json")
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    probe = StanceProbe(context, namespace)
    log = tmp_path / "node.log"
    with open(log, "w") as out:
        proc = subprocess.Popen([sys.executable, str(WRAPPER), "dqn_decision.node", "--ros-args", "-r",
                                 f"__ns:=/{namespace}"], env=env, stdout=out, stderr=subprocess.STDOUT, cwd=tmp_path,
                                start_new_session=True)
        try:
            assert probe.send_until_targets(proc, 60.0), f"no joint_targets (exit {proc.poll()}): {log.read_text()}"
            proc.send_signal(signal.SIGUSR1)
            dump = read_dump(tmp_path / "modules.json", 10.0)
        finally:
            probe.close()
            rclpy.try_shutdown(context=context)
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait(timeout=10)
    assert dump is not None, log.read_text()
    modules = dump["modules"]
    assert "dqn_decision.node_config" in modules and "rclpy" in modules, "the node ran (as __main__)"
    found = [m for m in modules if any(within(m, f) for f in NOT_IN_DECISION)]
    assert found == [], f"the running node has imported {found}"
