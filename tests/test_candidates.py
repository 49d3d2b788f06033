"""experiments/candidates: the sets kept as starts for later stages must still load and walk, or a
rename of a free parameter or a controller term would leave them unusable without notice."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

import reflexgait

ROOT = Path(__file__).resolve().parents[1]
DIR = ROOT / "experiments" / "candidates"
# candidates for a controller variant kept beside them rather than a shipped controller
CONTROLLER_OF = {"appendix_d-1.05-not-yielding.toml": DIR / "appendix_d-not-yielding.toml"}


def _params_files() -> list[Path]:
    return sorted(p for p in DIR.glob("*.toml") if "values" in tomllib.loads(p.read_text()))


def test_the_folder_holds_candidates() -> None:
    assert len(_params_files()) >= 5
    for name, ctrl in CONTROLLER_OF.items():
        assert (DIR / name).is_file() and ctrl.is_file()


def _rules(path: Path) -> list[str]:
    return [line for line in path.read_text().splitlines() if not line.lstrip().startswith("#")]


def test_the_controller_variant_is_the_shipped_rules_but_one_option() -> None:
    # a copy of the shipped rules would drift from them unnoticed: it may differ only in the
    # reading of the VAS knee gate
    variant = [line.replace(', knee_gate_reading = "not_yielding"', "") for line in _rules(DIR / "appendix_d-not-yielding.toml")]
    assert variant == _rules(ROOT / "controllers" / "appendix_d.toml")
    assert sum('knee_gate_reading = "not_yielding"' in line for line in _rules(DIR / "appendix_d-not-yielding.toml")) == 1


@pytest.mark.parametrize("path", _params_files(), ids=lambda p: p.stem)
def test_a_candidate_loads_and_walks(path: Path) -> None:
    doc = tomllib.loads(path.read_text())
    ctrl = str(CONTROLLER_OF.get(path.name, doc["controller"]))
    r = reflexgait.simulate(ctrl, params=str(path), duration=3.0, record=False)
    assert r.summary["walked"], f"{path.name} fell at {r.summary['sim_time']:.2f} s"
    assert r.summary["mean_speed"] > 0.5
