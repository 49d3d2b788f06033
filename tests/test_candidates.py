"""experiments/candidates: the sets kept as starts for later stages must still load and walk, or a
rename of a free parameter or a controller term would leave them unusable without notice."""

from __future__ import annotations

import itertools
import tomllib
from pathlib import Path

import numpy as np
import pytest

import reflexgait

ROOT = Path(__file__).resolve().parents[1]
DIR = ROOT / "experiments" / "candidates"
# candidates for a controller variant kept beside them rather than a shipped controller
CONTROLLER_OF = {
    "appendix_d-1.05-not-yielding.toml": DIR / "appendix_d-not-yielding.toml",
    "gh2010-prestim-sol.toml": DIR / "gh2010-stance-prestim.toml",
}


def _params_files() -> list[Path]:
    return sorted(p for p in DIR.glob("*.toml") if "values" in tomllib.loads(p.read_text()))


def test_the_folder_holds_candidates() -> None:
    assert len(_params_files()) >= 5
    for name, ctrl in CONTROLLER_OF.items():
        assert (DIR / name).is_file() and ctrl.is_file()


def _rules(path: Path) -> list[str]:
    return [line for line in path.read_text().splitlines() if not line.lstrip().startswith("#")]


def test_the_controller_variants_are_the_shipped_rules_but_their_one_change() -> None:
    # a copy of the shipped rules would drift from them unnoticed: the appendix_d variant may
    # differ only in the reading of the VAS knee gate, the gh2010 one only in SOL's and GAS's
    # stance prestimulations (two declarations and the constant term of two rules)
    variant = [line.replace(', knee_gate_reading = "not_yielding"', "") for line in _rules(DIR / "appendix_d-not-yielding.toml")]
    assert variant == _rules(ROOT / "controllers" / "appendix_d.toml")
    assert sum('knee_gate_reading = "not_yielding"' in line for line in _rules(DIR / "appendix_d-not-yielding.toml")) == 1
    pre = _rules(DIR / "gh2010-stance-prestim.toml")
    declared = [line for line in pre if line.startswith(("S0_SOL ", "S0_GAS "))]
    assert len(declared) == 2
    kept = [line.replace('"S0_SOL" }', '"S0" }').replace('"S0_GAS" }', '"S0" }') for line in pre if line not in declared]
    shipped = _rules(ROOT / "controllers" / "gh2010.toml")
    assert kept == [line.replace('name = "gh2010"', 'name = "gh2010-stance-prestim"') for line in shipped]
    assert sum('"S0_SOL" }' in line or '"S0_GAS" }' in line for line in pre) == 2
    rules = tomllib.loads((DIR / "gh2010-stance-prestim.toml").read_text())["rule"]
    for m in ("sol", "gas"):
        (rule,) = [r for r in rules if r["muscle"] == m and r["phase"] == "stance"]
        assert rule["terms"][0] == {"kind": "constant", "value": f"S0_{m.upper()}"}


def test_the_gh2010_variant_at_the_papers_prestimulation_walks_as_the_shipped_controller(tmp_path: Path) -> None:
    # with S0_SOL = S0_GAS = S0 (0.01) the variant is the shipped controller, bitwise; with values
    # of their own, the two prestimulations reach the stance laws they are named for
    values = tomllib.loads((ROOT / "controllers" / "params" / "gh2010" / "opt-1.3.toml").read_text())["values"]
    lines = ['format = 1', 'controller = "gh2010-stance-prestim"', "dt = 0.000125", "[values]"]
    lines += [f"{k} = {v!r}" for k, v in values.items()] + ["S0_SOL = 0.01", "S0_GAS = 0.01"]
    (tmp_path / "set.toml").write_text("\n".join(lines) + "\n")
    ctrl = str(DIR / "gh2010-stance-prestim.toml")
    shipped = reflexgait.simulate(duration=3.0)
    same = reflexgait.simulate(ctrl, params=str(tmp_path / "set.toml"), duration=3.0)
    assert all(np.array_equal(shipped.trajectory[k], same.trajectory[k]) for k in shipped.trajectory)
    # a stance stimulation is at least the muscle's own prestimulation (its force term is >= 0), a
    # swing one the shared S0; the shipped controller's stance values lie between the two early in
    # stance
    own = {"sol": 0.025, "gas": 0.015}
    moved = reflexgait.simulate(ctrl, params=str(tmp_path / "set.toml"), duration=3.0,
                                overrides={f"S0_{m.upper()}": v for m, v in own.items()})
    for (m, s0), side in itertools.product(own.items(), "lr"):
        s_moved, s_shipped = moved.trajectory[f"stim_{m}_{side}"], shipped.trajectory[f"stim_{m}_{side}"]
        assert np.all((s_moved == 0.01) | (s_moved >= s0)) and np.any(s_moved > 0.01), (m, side)
        assert np.any((s_shipped > 0.01) & (s_shipped < s0)), (m, side)


@pytest.mark.parametrize("name", sorted(CONTROLLER_OF))
def test_a_candidate_of_a_variant_names_its_controller_file_and_needs_it(name: str) -> None:
    # the variants keep or take a controller name of their own: without its file a set could walk
    # under the shipped rules (the appendix_d one falls there at 0.74 s)
    prov = tomllib.loads((DIR / name).read_text())["provenance"]
    assert ROOT / prov["controller_file"] == CONTROLLER_OF[name]
    with pytest.raises(reflexgait.ConfigError, match=r"provenance: controller_file: .*give that file as its controller"):
        reflexgait.simulate(params=str(DIR / name), duration=0.1)


@pytest.mark.parametrize("path", _params_files(), ids=lambda p: p.stem)
def test_a_candidate_loads_and_walks(path: Path) -> None:
    doc = tomllib.loads(path.read_text())
    ctrl = str(CONTROLLER_OF.get(path.name, doc["controller"]))
    r = reflexgait.simulate(ctrl, params=str(path), duration=3.0, record=False)
    assert r.summary["walked"], f"{path.name} fell at {r.summary['sim_time']:.2f} s"
    assert r.summary["mean_speed"] > 0.5
