"""Lines per package, before and after the redesign: the *.py files of each package's module folder, read from git.

A line is code if it holds a token that is neither a comment nor part of a docstring (a string standing alone as a
statement: module, class, function and attribute docstrings); doc and comment lines are the rest that hold those;
blank lines hold nothing. Figures go to bench/results/layout_lines.md and .json. Run:
.venv/bin/python bench/probes/probe_layout_lines.py [--before b489717] [--after HEAD]
"""

from __future__ import annotations

import argparse
import ast
import io
import json
import subprocess
import sys
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "bench" / "results"
PACKAGES = ("dog_common", "sim_bridge", "joint_executor", "dog_tools", "dqn_decision", "dog_learning")
NOT_CODE = {tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT, tokenize.ENCODING,
            tokenize.ENDMARKER}


def git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True, check=True).stdout


def count(source: str) -> dict:
    """total, code, doc, comment and blank lines of one module."""
    doc_lines = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            doc_lines.update(range(node.lineno, node.end_lineno + 1))
    code, comment = set(), set()
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        lines = range(tok.start[0], tok.end[0] + 1)
        if tok.type == tokenize.COMMENT:
            comment.add(tok.start[0])
        elif tok.type not in NOT_CODE and not (tok.type == tokenize.STRING and tok.start[0] in doc_lines):
            code.update(lines)
    total = len(source.splitlines())
    doc = doc_lines - code
    comment -= code | doc
    return {"files": 1, "lines": total, "code": len(code), "doc": len(doc), "comment": len(comment),
            "blank": total - len(code) - len(doc) - len(comment)}


def packages_at(rev: str) -> dict[str, dict]:
    files = git("ls-tree", "-r", "--name-only", rev).splitlines()
    out = {}
    for pkg in PACKAGES:
        sums = {"files": 0, "lines": 0, "code": 0, "doc": 0, "comment": 0, "blank": 0}
        for path in sorted(f for f in files if f.startswith(f"{pkg}/{pkg}/") and f.endswith(".py")):
            for key, value in count(git("show", f"{rev}:{path}")).items():
                sums[key] += value
        if sums["files"]:
            out[pkg] = sums
    return out


def markdown(results: dict) -> str:
    before, after = results["before"], results["after"]
    lines = ["# Lines per package (`python bench/probes/probe_layout_lines.py`)", "",
             f"The *.py files of each package's module folder (`PKG/PKG/`), before ({before['rev']}) and after "
             f"({after['rev']}) the redesign. Code: lines with a token that is neither a comment nor a docstring; "
             "doc: docstring lines (module, class, function and attribute docstrings).", "",
             "| package | files before | code before | doc before | all lines before | files after | code after | "
             "doc after | all lines after |", "|---|---|---|---|---|---|---|---|---|"]
    for pkg in PACKAGES:
        b, a = before["packages"].get(pkg), after["packages"].get(pkg)
        cells = [f"{c['files']} | {c['code']} | {c['doc']} | {c['lines']}" if c else "- | - | - | -" for c in (b, a)]
        lines.append(f"| {pkg} | {cells[0]} | {cells[1]} |")
    tb, ta = before["total"], after["total"]
    lines.append(f"| all | {tb['files']} | {tb['code']} | {tb['doc']} | {tb['lines']} | {ta['files']} | {ta['code']} | "
                 f"{ta['doc']} | {ta['lines']} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default="b489717")
    parser.add_argument("--after", default="HEAD")
    args = parser.parse_args()
    results = {}
    for name, rev in (("before", args.before), ("after", args.after)):
        packages = packages_at(rev)
        total = {key: sum(p[key] for p in packages.values()) for key in ("files", "lines", "code", "doc", "comment",
                                                                           "blank")}
        results[name] = {"rev": git("rev-parse", "--short", rev).strip(), "packages": packages, "total": total}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "layout_lines.json").write_text(json.dumps(results, indent=2) + "\n")
    (RESULTS / "layout_lines.md").write_text(markdown(results))
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
