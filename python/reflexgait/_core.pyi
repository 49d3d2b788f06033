"""Compiled core of reflexgait (Rust, PyO3). User-facing documentation lives in :mod:`reflexgait`."""

from typing import Any

import numpy as np
import numpy.typing as npt

class ConfigError(ValueError):
    """Rejected input; the message names the file, key path and allowed range."""

def builtin_controllers() -> list[str]:
    """Names of the shipped controllers."""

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
