"""Compiled core of reflexgait (Rust, PyO3). User-facing documentation lives in :mod:`reflexgait`."""

from typing import Any

import numpy as np
import numpy.typing as npt

class ConfigError(ValueError, TypeError):
    """Rejected input; the message names the file, key path and allowed range."""

def partial_set_note(controller: str, file: str) -> str | None:
    """Why a parameter file may not walk as meant: free values left to the controller file."""

def own_values_note(controller: str) -> str | None:
    """Why a controller file that kept a shipped name walks with its own values, or None."""

def summary_template() -> dict[str, Any]:
    """The summary's fields in order, each with a value of its kind (a default summary)."""

def build_target() -> str:
    """The instruction set the extension was compiled for ("x86-64-v3" or the baseline)."""

def builtin_controllers() -> list[str]:
    """Names of the shipped controllers."""

def builtin_files() -> list[str]:
    """Paths of every file shipped inside the library, as the repository holds them."""

def builtin_scenarios() -> list[str]:
    """Names of the shipped example scenarios."""

def builtin_params(controller: str) -> list[str]:
    """Names of the parameter sets shipped for a controller."""

def default_params(controller: str) -> str:
    """Name of the parameter set a controller uses when none is given."""

def simulate(
    model: str | None,
    controller: str,
    params: str | None,
    overrides: dict[str, float] | None,
    duration: float,
    record: bool,
    dt: float | None,
    terrain: str | None,
) -> tuple[dict[str, Any], dict[str, npt.NDArray[np.float64]] | None, str]:
    """Run one walk; returns (summary, trajectory or None if not recorded, resolved config TOML)."""

def bench_single(duration: float, repeats: int) -> dict[str, Any]:
    """Time single walks; keys rtf_median, rtf_all, steps_per_s."""

def bench_batch(n: int, duration: float, threads: int | None) -> dict[str, Any]:
    """Time a parallel batch of walks; keys walks_per_s, sim_s_per_wall_s, threads."""

def builtin_file(path: str) -> str:
    """Text of a file shipped inside the library."""

def evaluate_batch(
    model: str | None,
    controller: str,
    params: str | None,
    names: list[str],
    values: list[list[float]],
    duration: float,
    energy: bool = False,
    threads: int | None = None,
    dt: float | None = None,
    terrain: str | None = None,
) -> list[dict[str, Any]]:
    """Evaluate candidates in parallel (GIL released); one summary per row, in input order."""

def simulate_batch(
    model: str | None,
    rows: list[tuple[str, str | None, list[tuple[str, float]], str | None, float | None]],
    duration: float,
    energy: bool = True,
    threads: int | None = None,
    check_only: bool = False,
) -> list[dict[str, Any]]:
    """Simulate rows (controller, params, overrides, scenario, dt) in parallel; one summary per row."""

def rerun(file: str, text: str, record: bool = True) -> tuple[dict[str, Any], dict[str, Any] | None, str, str | None]:
    """Re-make a run from its resolved configuration text."""

def model_facts(config: str | None = None) -> dict[str, float]:
    """gravity, total_mass, body_weight, basal_rate, segment lengths and dt of a resolved configuration's model (None: built-in)."""

def model_ground(config: str) -> tuple[float, float, int]:
    """Lowest and highest point of a resolved configuration's own ground, and how many points it has."""

def step_check(controller: str = "gh2010", params: str | None = None, dt: float | None = None) -> dict[str, Any]:
    """Speed, cadence and step length over 5-25 s at dt against 1/64 ms; keys relative, converged, ..."""

def controller_params(controller: str, params: str | None = None) -> list[dict[str, Any]]:
    """Declared parameters of a controller with their current values and bounds."""

def forward_dynamics(q: list[float], v: list[float], tau: list[list[float]], model: str | None = None) -> list[float]:
    """Joint-space accelerations without contact, limits or muscles (a check of the mechanics)."""

def energy(q: list[float], v: list[float], model: str | None = None) -> tuple[float, float]:
    """Kinetic and potential energy [J]."""

def coordinate_names() -> list[str]:
    """Names of the generalized coordinates."""

def muscle_names() -> list[str]:
    """The muscles of each leg, in the order of every per-leg array and trajectory channel."""

def side_names() -> list[str]:
    """The leg suffixes of the trajectory channels (left, right)."""

#: The simulator's debounce of gait events [s], also the analysis's default.
EVENT_DEBOUNCE: float
EVENT_THRESHOLD: float
BUILD: str

def gait_events(
    time: npt.NDArray[np.float64], force: npt.NDArray[np.float64], threshold: float, debounce: float
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """One leg's debounced contact per sample, touchdown and lift-off times (the core's events rule)."""

def cost_of_transport(energy: float, basal_rate: float, mass: float, gravity: float, duration: float, distance: float) -> float:
    """(energy + basal_rate mass duration) / (mass gravity distance), the summary's formula."""
