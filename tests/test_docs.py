"""The docs stay true: paths named in ARCHITECTURE.md exist, every command is in the README."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from reflexgait.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]


def test_architecture_paths_exist() -> None:
    text = (ROOT / "ARCHITECTURE.md").read_text()
    names = set(re.findall(r"`([\w./-]+\.(?:rs|py|toml|md))`", text)) | set(re.findall(r"^([\w./-]+/)\s", text, re.M))
    assert names, "ARCHITECTURE.md names no paths"
    for n in names:
        if "*" in n or n.startswith("<"):
            continue
        hits = [p for base in (ROOT, ROOT / "crates/reflexgait-core/src", ROOT / "python/reflexgait") if (p := base / n).exists()]
        assert hits, f"ARCHITECTURE.md names {n!r}, which does not exist"


def test_every_command_is_in_the_readme() -> None:
    readme = (ROOT / "README.md").read_text()
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name in sub.choices:  # type: ignore[union-attr]
        assert f"reflexgait {name}" in readme, f"README does not show `reflexgait {name}`"


def test_every_shipped_set_is_in_the_readme() -> None:
    from reflexgait import _core

    readme = (ROOT / "README.md").read_text()
    for c in _core.builtin_controllers():
        for p in _core.builtin_params(c):
            assert f"`{p}`" in readme, f"README's table lacks {c}/{p}"


def test_the_readme_python_snippet_runs_as_written(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    text = (ROOT / "README.md").read_text()
    code = text.split("## Python API", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    code = code.replace("duration=10.0", "duration=1.0").replace("duration=5.0", "duration=0.5")  # keep the suite fast
    monkeypatch.chdir(ROOT)
    code = code.replace('"runs/api-example"', repr(str(tmp_path / "api-example")))
    exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "api-example" / "summary.json").is_file()
