"""The documentation keeps up with the code: every setting and every command is documented."""

from __future__ import annotations

import dataclasses
import re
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
            nested = getattr(cls(), f.name) if table != "run" else None
            if dataclasses.is_dataclass(nested):            # a nested table: [fit.feet], [tracking.init]
                section = text.split(f"### [{table}.{f.name}]", 1)
                assert len(section) == 2, f"[{table}.{f.name}] has no section in docs/config.md"
                body = section[1].split("\n### ", 1)[0]
                for g in dataclasses.fields(nested):
                    assert f"| `{g.name}` |" in body, f"[{table}.{f.name}] {g.name} is not in docs/config.md"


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


#: a reference to the history of the project's own development: a round of work or a session by
#: number, an issue by number or its targets, its planning roles. Figures in the docs are dated
#: or by version instead, and each stage's reasons are in its doc's "Why these settings".
HISTORY = re.compile(r"\b(?:sessions?|rounds?)[ -]+\d|\bissues?\s+#?\d|(?<![\w:&/])#\d+\b"
                     r"|\bthe\s+planners\b|\bthe\s+issue's", re.IGNORECASE)


def test_no_references_to_numbered_rounds_of_work_or_issues():
    root = DOCS.parent
    files = [root / "README.md", *sorted(DOCS.glob("*.md"))]
    for folder in ("src", "tests", "benchmarks"):
        files += sorted((root / folder).rglob("*.py"))
    found = []
    for path in files:
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if HISTORY.search(line):
                found.append(f"{path.relative_to(root)}:{n}: {line.strip()}")
    assert not found, ("history references (date the figure or link the docs instead):\n"
                       + "\n".join(found))


def _tracked_text_files():
    root = DOCS.parent
    for pattern in ("README.md", "docs/*.md", "src/hullmocap/**/*.py", "tests/**/*.py",
                    "benchmarks/*.py"):
        yield from root.glob(pattern)


def test_every_module_and_path_named_in_docs_and_docstrings_exists():
    """``hullmocap.x.y`` names and ``src/hullmocap/x.py``, ``tests/...``, ``docs/...`` paths in
    the README, docs, code and tests resolve (a module moved or renamed leaves none behind)."""
    import importlib

    root = DOCS.parent
    dotted = re.compile(r"(?<![\w/])hullmocap(?:\.[A-Za-z_]\w*)+")
    paths = re.compile(r"(?:src/)?hullmocap/[\w/]+\.py|(?<![\w/.])(?:tests|benchmarks|docs)/[\w/.-]+\.(?:py|md)")

    def resolves(ref: str) -> bool:
        parts = ref.split(".")
        for n in range(len(parts), 0, -1):
            try:
                obj = importlib.import_module(".".join(parts[:n]))
            except ImportError:
                continue
            for name in parts[n:]:
                if not hasattr(obj, name):
                    return False
                obj = getattr(obj, name)
            return True
        return False

    bad = []
    for file in _tracked_text_files():
        if file.resolve() == Path(__file__).resolve():      # its own examples
            continue
        text = file.read_text(encoding="utf-8")
        for m in dotted.finditer(text):
            ref = m.group(0).rstrip(".")
            if not ref.endswith((".py", ".md", ".toml", ".html", ".json")) and not resolves(ref):
                bad.append(f"{file.relative_to(root)}: {ref}")
        for m in paths.finditer(text):
            ref = m.group(0)
            if not (root / ("src/" + ref if ref.startswith("hullmocap/") else ref)).exists():
                bad.append(f"{file.relative_to(root)}: {ref}")
    assert not bad, "\n".join(bad)


def test_every_module_is_in_readmes_layout():
    """README's "Layout" names every module: a top-level one as ``name.py``, a subpackage's in
    the row of the table that names the subpackage (``sub/``)."""
    text = (DOCS.parent / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Layout", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| `")]
    package = DOCS.parent / "src" / "hullmocap"
    missing = []
    for path in sorted(package.rglob("*.py")):
        parts = path.relative_to(package).parts
        if path.name == "__init__.py" or "__pycache__" in parts:
            continue
        if len(parts) == 1:
            if f"`{path.name}`" not in section:
                missing.append(path.name)
            continue
        row = [r for r in rows if f"`{parts[0]}/`" in r.split("|")[1]]
        if not row or f"`{path.stem}`" not in row[0].split("|", 2)[2]:
            missing.append("/".join(parts))
    assert not missing, "not in README.md's Layout: " + ", ".join(missing)
