"""Test-session hooks shared by every test module."""

from __future__ import annotations

import pytest


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    # with pytest -n (make test), a group of tests runs on one worker in order: the long groups
    # (the browser, Ray) go first, so that the short tests fill the other workers meanwhile
    # rather than one worker finishing a group alone at the end
    items.sort(key=lambda item: item.get_closest_marker("xdist_group") is None)
