"""Command-line flags generated from frozen dataclasses: the helpers every package shares live in sim_bridge.flags."""

from sim_bridge.flags import add_dataclass_flags, field_docs, format_config, overrides_from_args  # noqa: F401
