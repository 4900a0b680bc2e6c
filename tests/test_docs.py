"""The documentation keeps up with the code: every setting and every command is documented."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from hullmocap.cli.main import main
from hullmocap.pipeline.config import STAGE_TABLES, RunConfig

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_every_setting_is_in_config_md():
    text = (DOCS / "config.md").read_text()
    tables = {"run": RunConfig, **STAGE_TABLES}
    for table, cls in tables.items():
        assert f"### [{table}]" in text, table
        for f in dataclasses.fields(cls):
            if f.name not in STAGE_TABLES:
                assert f"| `{f.name}` |" in text, f"[{table}] {f.name} is not in docs/config.md"


def test_every_command_and_option_is_in_cli_md():
    text = (DOCS / "cli.md").read_text()

    def walk(group, prefix):
        for name, cmd in group.commands.items():
            full = f"{prefix} {name}"
            assert f"`{full}" in text, f"{full} is not in docs/cli.md"
            for p in cmd.params:
                for opt in getattr(p, "opts", []):
                    if opt.startswith("--") and opt != "--help":
                        assert opt in text, f"{full} {opt} is not in docs/cli.md"
            if hasattr(cmd, "commands"):
                walk(cmd, full)
    walk(main, "hullmocap")
