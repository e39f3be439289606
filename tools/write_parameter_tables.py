"""Rewrite the parameter tables of docs/parameters.md from the nodes' dataclasses (the test checks they match)."""

from __future__ import annotations

import re
import sys
from pathlib import Path

from dog_common.params import markdown_table
from dqn_decision.node_config import parameter_specs as decision_specs
from dqn_decision.node_config import patrol_parameter_specs as patrol_specs
from joint_executor.node_config import parameter_specs as executor_specs
from sim_bridge.node_config import parameter_specs as sim_specs

NODES = (("sim_bridge", sim_specs), ("joint_executor", executor_specs), ("dqn_decision", decision_specs),
         ("dog_patrol", patrol_specs))


def main() -> int:
    path = Path(__file__).resolve().parents[1] / "docs" / "parameters.md"
    text = path.read_text()
    for name, specs in NODES:
        pattern = re.compile(rf"(## {name}\n\n)\| parameter \|.*?\n(?=\n|\Z)", re.S)
        if not pattern.search(text):
            print(f"no table under '## {name}' in {path}", file=sys.stderr)
            return 1
        text = pattern.sub(lambda m: m.group(1) + markdown_table(specs()) + "\n", text, count=1)
    path.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
