"""Command-line flags generated from frozen dataclasses: one flag per field, its docstring as the help."""

from __future__ import annotations

import argparse
import dataclasses

from .fields import field_docs


def _parser_for(annotation: str):
    """(argparse type, nargs) for a field annotation written as a string."""
    text = annotation.replace(" ", "")
    if text.startswith("tuple["):
        inner = text[len("tuple["):].split(",")[0]
        return {"int": int, "float": float, "str": str}[inner], "+"
    base = text.split("|")[0]
    return {"int": int, "float": float, "str": str}[base], None


def add_dataclass_flags(parser: argparse.ArgumentParser, cls, group: str | None = None, override_only: bool = False,
                        skip: tuple[str, ...] = ()) -> None:
    """Add `--field-name` for each field of `cls`; with `override_only`, the defaults are None (keep the preset's)."""
    target = parser.add_argument_group(group) if group else parser
    docs = field_docs(cls)
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        flag = "--" + f.name.replace("_", "-")
        default = None if override_only else f.default
        help_text = docs.get(f.name, "")
        if not override_only:
            help_text += f" (default: {f.default!r})"
        if str(f.type).replace(" ", "") == "bool":
            target.add_argument(flag, dest=f.name, action=argparse.BooleanOptionalAction, default=default, help=help_text)
            continue
        kind, nargs = _parser_for(str(f.type))
        target.add_argument(flag, dest=f.name, type=kind, nargs=nargs, default=default, help=help_text)


def overrides_from_args(args: argparse.Namespace, cls) -> dict:
    """The fields of `cls` given on the command line (not None), tuples restored."""
    out = {}
    for f in dataclasses.fields(cls):
        value = getattr(args, f.name, None)
        if value is not None:
            out[f.name] = tuple(value) if isinstance(value, list) else value
    return out


def format_config(config) -> str:
    """One `name = value` line per field of a dataclass instance."""
    width = max(len(f.name) for f in dataclasses.fields(config))
    return "\n".join(f"  {f.name:<{width}} = {getattr(config, f.name)!r}" for f in dataclasses.fields(config))
