"""Summarise a package's mutmut run (its staging folder's mutants/*.meta) as a Markdown table, one row per module.

A mutant listed in the equivalent-mutant file (its name in backticks at the start of a list item) is counted as
equivalent, not as a survivor. Exit status 1 when a survivor is neither killed nor listed, or a module is below
the target, so that `make mutation` fails on an unexplained survivor.
"""

from __future__ import annotations

import argparse
import configparser
import json
import re
import sys
from pathlib import Path

TARGET = 0.90

STATUS = {1: "killed", 3: "killed", 0: "survived", 5: "no tests", 33: "no tests", 34: "skipped", 36: "timeout",
          24: "timeout", -24: "timeout", 152: "timeout", 255: "timeout", 37: "killed", None: "not checked"}
"""mutmut's exit codes (mutmut.stats.status_by_exit_code); a type-checker catch counts as killed."""


def equivalent_names(path: Path) -> dict[str, str]:
    """{mutant name: reason} from lines `- `NAME`: reason` of the equivalent-mutant file."""
    found = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            m = re.match(r"\s*[-*]\s+`([^`]+__mutmut_\d+)`\s*[:—-]?\s*(.*)", line)
            if m:
                found[m.group(1)] = m.group(2).strip()
    return found


def module_rows(stage: Path, equivalent: dict[str, str]) -> tuple[list[dict], list[str]]:
    cfg = configparser.ConfigParser()
    cfg.read(stage / "setup.cfg")
    files = [f for f in cfg.get("mutmut", "only_mutate").split("\n") if f.strip()]
    rows, unexplained = [], []
    for rel in files:
        meta = stage / "mutants" / (rel + ".meta")
        codes = json.loads(meta.read_text())["exit_code_by_key"] if meta.is_file() else {}
        counts = {"killed": 0, "timeout": 0, "survived": 0, "equivalent": 0, "no tests": 0, "other": 0}
        for name, code in sorted(codes.items()):
            status = STATUS.get(code, "other")
            if status in ("survived", "no tests") and name in equivalent:
                status = "equivalent"
            elif status in ("survived", "no tests", "not checked", "skipped", "other"):
                unexplained.append(f"{name}: {status}")
            counts[status if status in counts else "other"] += 1
        total = len(codes)
        detected = counts["killed"] + counts["timeout"]
        scored = total - counts["equivalent"]
        rows.append({"module": rel, "mutants": total, **counts,
                     "killed_pct": 100.0 * detected / total if total else 0.0,
                     "score_pct": 100.0 * detected / scored if scored else 100.0})
    return rows, unexplained


def markdown(package: str, rows: list[dict], unexplained: list[str], seconds: int | None) -> str:
    lines = [f"# Mutation testing (mutmut): {package}", "",
             f"`make mutation PKG={package}` (tools/mutation/run.sh): mutmut over the package's pure modules",
             f"(tools/mutation/{package}.cfg), one child process at nice 19.",
             "Score = (killed + timeout) / (mutants − equivalent); equivalent mutants are listed with their reason in",
             "`tests/mutation_equivalent.md`.", "",
             "| module | mutants | killed | timeout | survived | equivalent | no tests | killed / all | score |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| `{r['module']}` | {r['mutants']} | {r['killed']} | {r['timeout']} | {r['survived']} | "
                     f"{r['equivalent']} | {r['no tests']} | {r['killed_pct']:.1f} % | **{r['score_pct']:.1f} %** |")
    total = {k: sum(r[k] for r in rows) for k in ("mutants", "killed", "timeout", "survived", "equivalent", "no tests")}
    scored = total["mutants"] - total["equivalent"]
    detected = total["killed"] + total["timeout"]
    lines.append(f"| all | {total['mutants']} | {total['killed']} | {total['timeout']} | {total['survived']} | "
                 f"{total['equivalent']} | {total['no tests']} | "
                 f"{100.0 * detected / max(1, total['mutants']):.1f} % | **{100.0 * detected / max(1, scored):.1f} %** |")
    lines.append("")
    if seconds is not None:
        lines += [f"Run time: {seconds} s.", ""]
    unchecked = [u for u in unexplained if u.endswith(": not checked")]
    survivors = [u for u in unexplained if u not in unchecked]
    if unchecked:
        lines += [f"{len(unchecked)} mutants not checked: the run stopped before them; `make mutation` resumes it.", ""]
    if survivors:
        lines += ["Survivors neither killed nor listed as equivalent:", ""] + [f"- `{u}`" for u in survivors] + [""]
    elif not unchecked:
        lines += ["Every surviving mutant is listed as equivalent.", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--stage", required=True, help="folder mutmut ran in (build/mutation/<pkg>)")
    parser.add_argument("--package", required=True, help="the package it mutated")
    parser.add_argument("--equivalent", default="tests/mutation_equivalent.md")
    parser.add_argument("--out", required=True, help="bench/results/mutation_<pkg>.md")
    parser.add_argument("--seconds", type=int, default=None, help="wall time of the run")
    args = parser.parse_args(argv)
    rows, unexplained = module_rows(Path(args.stage), equivalent_names(Path(args.equivalent)))
    text = markdown(args.package, rows, unexplained, args.seconds)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text)
    print(text)
    low = [r["module"] for r in rows if r["score_pct"] < 100.0 * TARGET]
    if low:
        print(f"below the {TARGET:.0%} target: {', '.join(low)}", file=sys.stderr)
    return 1 if unexplained or low else 0


if __name__ == "__main__":
    sys.exit(main())
