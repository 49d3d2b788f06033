"""A copy of the shipped model folder with edits, for the tests of what a user's model may hold."""

from __future__ import annotations

import shutil
from pathlib import Path

MODEL = Path(__file__).resolve().parents[1] / "models" / "gh2010"


def edited_model(dest: Path, edits: dict[str, tuple[str, str]] | None = None) -> Path:
    """``models/gh2010`` copied to ``dest``, each file's text with ``old`` replaced once by ``new``
    (``edits``: file name -> (old, new)); an ``old`` the file does not hold fails the test, so an
    edit cannot silently miss after the shipped file changes."""
    shutil.copytree(MODEL, dest)
    for name, (old, new) in (edits or {}).items():
        text = (dest / name).read_text()
        assert old in text, f"{name} does not hold {old!r}"
        (dest / name).write_text(text.replace(old, new, 1))
    return dest
