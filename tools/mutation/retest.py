"""Prepare a package's mutation staging folder: its setup.cfg, and a resumed run that tests the survivors again.

mutmut 3.8.1 keeps a mutant's verdict while its function's source is unchanged, also when the tests changed, and it
maps tests to functions only for test names it has not seen. So a resumed run would neither rerun a survivor nor see
what an edited test now covers. This sets every verdict other than killed or timeout back to "not checked" and empties
the test map in mutants/mutmut-stats.json, which has mutmut collect it again (one run of the selected tests).

mutmut resets every verdict when the test selection changes. When test files were only added, a killed mutant stays
killed (and the survivors are tested again anyway), so the stored fingerprint is moved on to the new selection and the
verdicts are kept; any other change of the selection still resets them.
"""

from __future__ import annotations

import argparse
import configparser
import hashlib
import json
from pathlib import Path

DETECTED = {1, 3, 37, 36, 24, -24, 152, 255}
"""mutmut's exit codes for killed, caught by the type checker, and timeout (mutmut.stats.status_by_exit_code)."""


def write_setup_cfg(stage: Path, common: Path, package: Path) -> list[str]:
    """Write stage/setup.cfg: the common [mutmut] keys, then the package's; return the test selection."""
    cfg = configparser.ConfigParser(interpolation=None)
    cfg.read([common, package])
    with open(stage / "setup.cfg", "w") as f:
        f.write(f"# Made by tools/mutation/retest.py from {common.name} and {package.name}.\n")
        cfg.write(f)
    return [x for x in cfg.get("mutmut", "pytest_add_cli_args_test_selection").split("\n") if x]


def selection_hash(selection: list[str]) -> str:
    """mutmut 3.8.1's fingerprint of a test selection (Config.config_fingerprint()["test_selection"])."""
    return hashlib.sha256(repr(tuple(selection)).encode()).hexdigest()[:12]


def files_only_added(old: list[str], new: list[str]) -> bool:
    """Whether `new` is `old` with test files added (the same options, nothing taken away)."""
    return all(x in new for x in old) and all(x.startswith("tests/") and x.endswith(".py") for x in new if x not in old)


def reset_survivors(stage: Path) -> int:
    """Set the verdicts that are not killed or timeout back to None; the number reset."""
    count = 0
    for meta in (stage / "mutants").rglob("*.py.meta"):
        data = json.loads(meta.read_text())
        codes = data.get("exit_code_by_key", {})
        reset = [k for k, code in codes.items() if code is not None and code not in DETECTED]
        for k in reset:
            codes[k] = None
        if reset:
            meta.write_text(json.dumps(data, indent=4))
            count += len(reset)
    return count


def forget_test_map(stage: Path, selection: list[str]) -> bool:
    """Empty mutmut's test-to-function map so that the next run collects it again; False if there is none yet."""
    path = stage / "mutants" / "mutmut-stats.json"
    last = stage / "test_selection.json"
    if not path.is_file():
        last.write_text(json.dumps(selection))
        return False
    data = json.loads(path.read_text())
    data["tests_by_mangled_function_name"] = {}
    data["duration_by_test"] = {}
    old = json.loads(last.read_text()) if last.is_file() else None
    fingerprint = data.get("config_fingerprint", {})
    same_as_last = old is not None and fingerprint.get("test_selection") == selection_hash(old)
    if same_as_last and files_only_added(old, selection):
        fingerprint["test_selection"] = selection_hash(selection)
    path.write_text(json.dumps(data))
    last.write_text(json.dumps(selection))
    return True


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--stage", type=Path, required=True, help="the package's staging folder")
    parser.add_argument("--common", type=Path, required=True, help="tools/mutation/setup.cfg")
    parser.add_argument("--package", type=Path, required=True, help="tools/mutation/<pkg>.cfg")
    args = parser.parse_args(argv)
    selection = write_setup_cfg(args.stage, args.common, args.package)
    if forget_test_map(args.stage, selection):
        print(f"mutation: resuming {args.stage}: {reset_survivors(args.stage)} survivors to test again")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
