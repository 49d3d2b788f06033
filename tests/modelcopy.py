"""A copy of the shipped model folder with edits, for the tests of what a user's model may hold."""

from __future__ import annotations

import shutil
from pathlib import Path

MODEL = Path(__file__).resolve().parents[1] / "models" / "gh2010"


Edit = tuple[str, str]


def edited_model(dest: Path, edits: dict[str, Edit | list[Edit]] | None = None) -> Path:
    """``models/gh2010`` copied to ``dest``, each file's text with ``old`` replaced once by ``new``
    (``edits``: file name -> (old, new), or a list of them); an ``old`` the file does not hold
    fails the test, so an edit cannot silently miss after the shipped file changes."""
    shutil.copytree(MODEL, dest)
    for name, pairs in (edits or {}).items():
        text = (dest / name).read_text()
        for old, new in [pairs] if isinstance(pairs, tuple) else pairs:
            assert old in text, f"{name} does not hold {old!r}"
            text = text.replace(old, new, 1)
        (dest / name).write_text(text)
    return dest
