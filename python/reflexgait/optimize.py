"""CMA-ES optimization of a controller's free parameters.

A run is described by an experiment TOML file (see ``experiments/`` and docs/optimize.md). Every
generation is evaluated in one call into the Rust core (rayon, GIL released) or spread over a Ray
cluster; both give the same numbers, because each rollout is deterministic and results come back
in input order. After every generation the whole optimizer state, including the random generator
pycma draws from (its own, so that code beside it drawing from numpy's cannot move it), is
checkpointed atomically, so ``resume=True`` continues a killed run and reaches
the same result as an uninterrupted one.

Example:
    >>> from reflexgait.optimize import optimize, load_config
    >>> cfg = load_config("experiments/opt_gh2010_1p3.toml")     # doctest: +SKIP
    >>> result = optimize(cfg, out_dir="runs/opt-1.3")            # doctest: +SKIP
"""

from __future__ import annotations

import contextlib
import csv
import functools
import io
import json
import logging
import math
import os
import pickle
import shutil
import signal
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from reflexgait import THREADS_MAX, _core
from reflexgait import _is_path  # the rule of reflexgait.simulate: a file, not a shipped name
from reflexgait.io import atomic_write_bytes, atomic_write_text, check_replaceable, check_writable, flag_arg, make_dir, move_aside, refuse_working_directory, stale_siblings
from reflexgait.io import short_repr as _short

from reflexgait._toml import tomllib

ConfigError = _core.ConfigError

#: Fitness of a candidate whose simulation diverged: worse than any fall.
DIVERGED_COST = 3000.0
#: Candidates that fall score in [FALL_BASE, FALL_BASE + 1000): always worse than any walker.
FALL_BASE = 1000.0
#: Walkers' weighted terms are capped below this, so the stages never overlap.
WALK_CAP = 999.0

TERM_KINDS = ("speed", "cadence", "energy", "limit_torque", "grf_excess", "trunk_excursion", "python")

#: A user objective term: called with a candidate's summary dict, returns a float (lower is better).
UserTerm = Callable[[dict[str, Any]], float]


def _err(file: str, key: str, msg: str) -> ConfigError:
    return ConfigError(f"{file}: {key}: {msg}" if key else f"{file}: {msg}")


# --------------------------------------------------------------------------- configuration


@dataclass
class Term:
    """One weighted objective term."""

    kind: str
    weight: float
    target: float | None = None
    band: float = 0.0
    function: UserTerm | None = None
    name: str = ""
    #: ``function`` as the file gives it, the key path that errors name, and the absolute path of
    #: the module file a ``module:attr`` term came from
    spec: str = ""
    key: str = ""
    source: str = ""


@dataclass
class Extra:
    """An optimizable value outside the controller, e.g. ``init.forward_speed``."""

    name: str
    min: float
    max: float
    value: float | None = None


@dataclass
class Config:
    """A resolved experiment."""

    file: str
    controller: str
    params: str | None
    model: str | None
    duration: float
    dt: float | None
    stage: str
    terms: list[Term]
    popsize: int
    sigma0: float
    max_generations: int
    seed: int
    free: list[str] | None
    extras: list[Extra]
    stop_walk_duration: float | None
    stop_speed_tol: float | None
    scenarios: list[tuple[str, str]] = field(default_factory=list)
    also_dt: list[float] = field(default_factory=list)
    backend: str = "local"
    address: str | None = None
    threads: int | None = None
    text: str = ""
    raw: dict[str, Any] = field(default_factory=dict)


def _num(file: str, t: dict[str, Any], key: str, path: str, lo: float, hi: float, default: float | None = None) -> float:
    if key not in t:
        if default is None:
            raise _err(file, f"{path}{key}", "missing required key")
        return default
    v = t[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
        raise _err(file, f"{path}{key}", f"must be a number in [{lo}, {hi}], got {_short(v)}")
    return float(v)


def _int(file: str, t: dict[str, Any], key: str, path: str, lo: float, hi: float, default: float) -> int:
    v = float(_num(file, t, key, path, lo, hi, default))
    if not v.is_integer():
        raise _err(file, f"{path}{key}", f"must be a whole number in [{lo:.10g}, {hi:.10g}], got {_short(t[key])}")
    return int(v)


def _same_toml(a: object, b: str) -> bool:
    try:
        return isinstance(a, str) and tomllib.loads(a) == tomllib.loads(b)
    except tomllib.TOMLDecodeError:
        return False


def _table(file: str, t: dict[str, Any], key: str, path: str) -> dict[str, Any]:
    v = t.get(key, {})
    if not isinstance(v, dict):
        raise _err(file, f"{path}{key}", f"must be a table ([{path}{key}]), got {_short(v)}")
    return v


def _table_list(file: str, t: dict[str, Any], key: str, path: str) -> list[dict[str, Any]]:
    v = t.get(key, [])
    if not isinstance(v, list):
        raise _err(file, f"{path}{key}", f"must be an array of tables ([[{path}{key}]]), got {_short(v)}")
    for i, x in enumerate(v):
        if not isinstance(x, dict):
            raise _err(file, f"{path}{key}[{i}]", f"must be a table ([[{path}{key}]]), got {_short(x)}")
    return v


def _opt_str(file: str, t: dict[str, Any], key: str, path: str) -> str | None:
    v = t.get(key)
    if v is not None and not isinstance(v, str):
        raise _err(file, f"{path}{key}", f"must be a string, got {_short(v)}")
    return v


def _check_keys(file: str, t: dict[str, Any], allowed: Sequence[str], path: str) -> None:
    for k in t:
        if k not in allowed:
            raise _err(file, f"{path}{k}", f"unknown key (allowed: {', '.join(allowed)})")


def load_config(path: str | os.PathLike[str], user_terms: dict[str, UserTerm] | None = None) -> Config:
    """Read and check an experiment file.

    Args:
        path: The TOML file.
        user_terms: Python objective terms by name, for ``kind = "python"`` terms that name them
            with ``function = "name"`` (alternatively ``function = "module:attr"`` is imported).

    Raises:
        ConfigError: naming the file, the key and the allowed range.
        FileNotFoundError: If there is no such file.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise ConfigError(f"<arguments>: path: must be an experiment file path, got {_short(path)}")
    file = str(path)
    if not Path(path).exists():
        raise FileNotFoundError(f"experiment file not found: {file}")
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise _err(file, "", f"cannot read: {e.strerror or e}") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise _err(file, "", f"invalid TOML: {e}") from None
    return config_from_dict(raw, file=file, text=text, user_terms=user_terms, base_dir=Path(path).parent)


def _beside(base_dir: Path | None, value: str) -> str:
    """A relative file path of an experiment, found beside the experiment file (as its scenarios
    and a batch CSV's cells are), whatever the working directory; absolute paths and paths of an
    experiment given as a dict stay as they are."""
    if base_dir is None or Path(value).is_absolute():
        return value
    return str(base_dir / value)


def config_from_dict(
    raw: dict[str, Any],
    file: str = "<config>",
    text: str = "",
    user_terms: dict[str, UserTerm] | None = None,
    base_dir: str | os.PathLike[str] | None = None,
) -> Config:
    """Check an experiment given as a dict (the parsed TOML).

    Relative paths in it (a controller or params file, the model folder, scenarios, and the
    modules of ``module:attr`` terms) are found in ``base_dir``, the experiment file's folder when
    :func:`load_config` reads one; without it, in the working directory.
    """
    base = Path(base_dir) if base_dir is not None else None
    _check_keys(file, raw, ["format", "controller", "model", "simulation", "objective", "optimizer", "backend"], "")
    if "format" not in raw:
        raise _err(file, "format", "missing required key (format = 1)" + ("; the file is empty" if not raw else ""))
    if raw.get("format") != 1:
        raise _err(file, "format", f"must be 1, got {raw.get('format')!r}")
    c = _table(file, raw, "controller", "")
    _check_keys(file, c, ["name", "params"], "controller.")
    controller = c.get("name", "gh2010")
    if not isinstance(controller, str):
        raise _err(file, "controller.name", f"must be a controller name or file path (a string), got {_short(controller)}")
    if _is_path(controller):
        controller = _beside(base, controller)
    params = c.get("params")
    if params is not None and not isinstance(params, str):
        raise _err(file, "controller.params", f"must be a parameter set name or file path (a string), got {_short(params)}")
    if params is not None and _is_path(params):
        params = _beside(base, params)
    try:
        _core.controller_params(controller, params)
    except ConfigError as e:
        # the core names the controller and start set as arguments; here they are this file's keys
        for prefix, key in (("<params>: params: ", "controller.params"), ("<controller>: controller: ", "controller.name")):
            if str(e).startswith(prefix):
                raise _err(file, key, str(e)[len(prefix):]) from None
        raise
    m = _table(file, raw, "model", "")
    _check_keys(file, m, ["dir"], "model.")
    model = m.get("dir") or None
    if model is not None and not isinstance(model, str):
        raise _err(file, "model.dir", f"must be a model directory path (a string), got {_short(model)}")
    if model is not None:
        model = _beside(base, model)
        if not Path(model).is_dir():
            what = "is a file, not a model directory" if Path(model).exists() else "no such model directory"
            raise _err(file, "model.dir", f"{what}: {model}")
    s = _table(file, raw, "simulation", "")
    _check_keys(file, s, ["duration", "dt", "also_dt"], "simulation.")
    duration = _num(file, s, "duration", "simulation.", 0.1, 3600.0, 20.0)
    dt = _num(file, s, "dt", "simulation.", 1e-6, 0.01) if "dt" in s else None
    also = s.get("also_dt", [])
    if not isinstance(also, list):
        raise _err(file, "simulation.also_dt", "must be a list of time steps [s]")
    also_dt = [_num(file, {f"[{i}]": v}, f"[{i}]", "simulation.also_dt", 1e-6, 0.01) for i, v in enumerate(also)]

    o = _table(file, raw, "objective", "")
    _check_keys(file, o, ["stage", "term", "scenarios"], "objective.")
    scenarios: list[tuple[str, str]] = []
    sc_list = o.get("scenarios", [])
    if not isinstance(sc_list, list) or not all(isinstance(x, str) for x in sc_list):
        raise _err(file, "objective.scenarios", "must be a list of scenario file paths")
    for i, sp in enumerate(sc_list):
        path = Path(_beside(base, sp))
        try:
            scenarios.append((str(path), path.read_text()))
        except OSError as e:
            raise _err(file, f"objective.scenarios[{i}]", f"cannot read {path}: {e.strerror or e}") from None
    stage = o.get("stage", "time")
    if stage not in ("time", "distance"):
        raise _err(file, "objective.stage", f"must be one of time, distance, got {stage!r}")
    terms = []
    for i, t in enumerate(_table_list(file, o, "term", "objective.")):
        p = f"objective.term[{i}]."
        _check_keys(file, t, ["kind", "weight", "target", "band", "function", "name"], p)
        kind = t.get("kind")
        if kind not in TERM_KINDS:
            raise _err(file, p + "kind", f"must be one of {', '.join(TERM_KINDS)}, got {kind!r}")
        term = Term(kind=kind, weight=_num(file, t, "weight", p, 0.0, 1e6, 1.0), name=t.get("name", kind), key=f"{file}: {p}function")
        if kind == "speed":
            term.target = _num(file, t, "target", p, 0.0, 5.0)
            term.band = _num(file, t, "band", p, 0.0, 5.0, 0.0)
        if kind == "cadence":
            term.target = _num(file, t, "target", p, 10.0, 300.0)
            term.band = _num(file, t, "band", p, 0.0, 300.0, 0.0)
        if kind == "python":
            fn = t.get("function")
            if not isinstance(fn, str):
                raise _err(file, p + "function", "must name a Python function (a registered name or module:attr)")
            term.function, term.source = _resolve_function(file, p + "function", fn, user_terms or {}, base)
            term.spec = fn
        terms.append(term)

    z = _table(file, raw, "optimizer", "")
    _check_keys(file, z, ["popsize", "sigma0", "max_generations", "seed", "free", "extra", "stop_walk_duration", "stop_speed_tol"], "optimizer.")
    free = z.get("free")
    if free is not None and (not isinstance(free, list) or not all(isinstance(x, str) for x in free)):
        raise _err(file, "optimizer.free", "must be a list of parameter names")
    if free is not None and len(set(free)) != len(free):
        twice = sorted({x for x in free if free.count(x) > 1})
        raise _err(file, "optimizer.free", f"names {', '.join(twice)} more than once")
    extras = []
    for i, e in enumerate(_table_list(file, z, "extra", "optimizer.")):
        p = f"optimizer.extra[{i}]."
        _check_keys(file, e, ["name", "min", "max", "value"], p)
        name = e.get("name")
        if not isinstance(name, str) or name not in INIT_EXTRAS:
            got = f", got {name!r}" if isinstance(name, str) else ""
            raise _err(file, p + "name", f"must be an initial-state value: init.forward_speed or init.<left|right>.<ankle|knee|hip>_deg{got}")
        lo = _num(file, e, "min", p, -1e3, 1e3)
        hi = _num(file, e, "max", p, -1e3, 1e3)
        if not hi > lo:
            raise _err(file, p + "max", f"must be greater than min ({lo})")
        val = _num(file, e, "value", p, lo, hi) if "value" in e else None
        if any(x.name == name for x in extras):
            raise _err(file, p + "name", f"{name} is an extra already (optimizer.extra[{[x.name for x in extras].index(name)}])")
        extras.append(Extra(name, lo, hi, val))
    b = _table(file, raw, "backend", "")
    _check_keys(file, b, ["kind", "address", "threads"], "backend.")
    backend = b.get("kind", "local")
    if backend not in ("local", "ray"):
        raise _err(file, "backend.kind", f"must be one of local, ray, got {backend!r}")
    threads = _int(file, b, "threads", "backend.", 0, THREADS_MAX, 0) or None
    cfg = Config(
        file=file,
        controller=controller,
        params=params,
        model=model,
        duration=duration,
        dt=dt,
        stage=stage,
        terms=terms,
        popsize=_int(file, z, "popsize", "optimizer.", 4, 10000, 16),
        sigma0=_num(file, z, "sigma0", "optimizer.", 1e-6, 10.0, 0.1),
        max_generations=_int(file, z, "max_generations", "optimizer.", 1, 1e6, 100),
        seed=_int(file, z, "seed", "optimizer.", 1, 2**31 - 1, 1),
        free=free,
        extras=extras,
        stop_walk_duration=_num(file, z, "stop_walk_duration", "optimizer.", 0.1, 3600.0) if "stop_walk_duration" in z else None,
        stop_speed_tol=_num(file, z, "stop_speed_tol", "optimizer.", 0.0, 5.0) if "stop_speed_tol" in z else None,
        scenarios=scenarios,
        also_dt=also_dt,
        backend=backend,
        address=_opt_str(file, b, "address", "backend.") or None,
        threads=threads,
        text=text,
        raw=raw,
    )
    if cfg.stop_walk_duration is not None and cfg.stop_walk_duration > cfg.duration:
        raise _err(file, "optimizer.stop_walk_duration", f"must be at most simulation.duration ({cfg.duration})")
    return cfg


def _resolve_function(file: str, key: str, spec: str, registry: dict[str, UserTerm], base: Path | None = None) -> tuple[UserTerm, str]:
    """The function a term names, and the absolute path of the module file it came from ("" for a
    registered name, or a module of a package, which run alone would lose its relative imports)."""
    source = ""
    if spec in registry:
        fn = registry[spec]
    elif ":" in spec:
        import importlib

        mod, _, attr = spec.rpartition(":")
        # the module is found beside the experiment file and in the working directory, whether the
        # program was started as `reflexgait` or as `python -m reflexgait` (which alone puts the
        # working directory on sys.path); or it is a file, `path/to/terms.py:attr`, which is how
        # config.resolved.toml names it so that the run repeats from anywhere
        extra = [str(d) for d in (base, Path.cwd()) if d is not None and str(d) not in sys.path]
        sys.path[:0] = extra
        try:
            if mod.endswith(".py"):
                import importlib.util

                path = Path(_beside(base, mod))
                if not path.is_file():
                    raise ImportError(f"no file {path}")
                # its own folder too, for what it imports from beside it
                if str(path.parent) not in sys.path:
                    sys.path.insert(0, str(path.parent))
                    extra.append(str(path.parent))
                ms = importlib.util.spec_from_file_location(path.stem, path)
                assert ms is not None and ms.loader is not None
                module = importlib.util.module_from_spec(ms)
                ms.loader.exec_module(module)
                fn = getattr(module, attr)
                source = str(path.resolve())
            else:
                module = importlib.import_module(mod)
                fn = getattr(module, attr)
                if "." not in mod and getattr(module, "__file__", None):
                    source = str(Path(module.__file__).resolve())
        except (ImportError, AttributeError) as e:
            raise _err(file, key, f"cannot import {spec!r}: {e}") from None
        except Exception as e:  # the module itself failed while it was imported
            raise _err(file, key, f"importing {spec!r} failed: {type(e).__name__}: {_short(str(e), 160)}") from None
        finally:
            for d in extra:
                sys.path.remove(d)
    else:
        raise _err(file, key, f"unknown function {spec!r}; register it via user_terms or use module:attr")
    if not callable(fn):
        raise _err(file, key, f"{spec!r} is not a function (a {type(fn).__name__}); it must take a candidate's summary dict and return a number")
    return fn, source  # type: ignore[return-value]


# --------------------------------------------------------------------------- objective


def cost(summary: dict[str, Any], cfg: Config) -> float:
    """Staged cost of one candidate: diverged > fell (earlier is worse) > walked (weighted terms)."""
    if summary.get("fall_reason") == "diverged":
        return DIVERGED_COST
    if not summary["walked"]:
        if cfg.stage == "distance":
            # d / (d + D) rises with every metre walked and stays below 1, so a candidate that
            # walks further always ranks above one that falls sooner, however far either goes
            # (D, the distance of the walk at 1 m/s, only sets how fast the cost falls)
            d = max(float(summary["distance"]), 0.0)
            frac = d / (d + max(cfg.duration * 1.0, 1e-9))
        else:
            frac = summary["sim_time"] / cfg.duration
        return FALL_BASE + 1000.0 * (1.0 - min(max(frac, 0.0), 0.999999))
    total = 0.0
    for t in cfg.terms:
        if t.weight == 0.0:
            continue  # switched off: its value, even a missing one (0 x inf), counts nothing
        total += t.weight * term_value(t, summary)
    if not math.isfinite(total):
        return FALL_BASE - 0.5
    return min(max(total, 0.0), WALK_CAP)


def _measure(s: dict[str, Any], key: str) -> float:
    # a measure the walk gave no sample of is None (the cadence of a walk with one step): an
    # infinite term, which ranks the candidate below every walker that has it
    v = s.get(key)
    return float(v) if v is not None and math.isfinite(float(v)) else math.inf


def term_value(t: Term, s: dict[str, Any]) -> float:
    """Unweighted value of one term for a walker."""
    if t.kind == "speed":
        assert t.target is not None
        return max(0.0, abs(_measure(s, "mean_speed") - t.target) - t.band)
    if t.kind == "cadence":
        assert t.target is not None
        return max(0.0, abs(_measure(s, "cadence") - t.target) - t.band)
    if t.kind == "energy":
        c = s.get("cost_of_transport")
        return float("inf") if c is None else float(c)
    if t.kind == "limit_torque":
        return s["limit_torque"] / max(s["sim_time"], 1e-9)
    if t.kind == "grf_excess":
        return s["grf_excess"] / max(s["sim_time"], 1e-9)
    if t.kind == "trunk_excursion":
        return s["trunk_excursion"]
    assert t.function is not None
    try:
        v = t.function(s)
    except Exception as e:
        raise ConfigError(f"{t.key}: {t.spec or t.name} raised {type(e).__name__}: {_short(str(e), 160)}") from None
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or math.isnan(v):
        raise ConfigError(f"{t.key}: {t.spec or t.name} must return a number for the candidate's summary, returned {_short(v)}"
                          " (a measure the walk has no sample of is None in the summary)")
    return float(v)


# --------------------------------------------------------------------------- parameter space


@dataclass
class Space:
    """Maps CMA-ES coordinates u to parameter values x = x0 + scale * u, within [min, max]."""

    names: list[str]
    x0: np.ndarray
    scale: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    def to_x(self, u: np.ndarray) -> np.ndarray:
        return np.clip(self.x0 + self.scale * np.asarray(u, dtype=float), self.lo, self.hi)

    def bounds_u(self) -> list[list[float]]:
        return [list((self.lo - self.x0) / self.scale), list((self.hi - self.x0) / self.scale)]


def make_space(cfg: Config) -> Space:
    """The free parameters and extras of an experiment, with their start values and bounds."""
    decl = _core.controller_params(cfg.controller, cfg.params)
    by_name = {d["name"]: d for d in decl}
    names: list[str] = []
    x0, lo, hi = [], [], []
    wanted = cfg.free if cfg.free is not None else [d["name"] for d in decl if d["free"]]
    for n in wanted:
        d = by_name.get(n)
        if d is None:
            raise _err(cfg.file, "optimizer.free", f"unknown parameter {n!r} of controller {cfg.controller}")
        if not d["free"]:
            raise _err(cfg.file, "optimizer.free", f"parameter {n!r} is not declared free (free = true, with the bounds of its search) in the controller")
        names.append(n)
        x0.append(d["value"])
        lo.append(d["min"])
        hi.append(d["max"])
    init_defaults = _init_defaults(cfg) if any(e.value is None for e in cfg.extras) else {}
    for e in cfg.extras:
        names.append(e.name)
        v = e.value if e.value is not None else init_defaults.get(e.name)
        if v is None:
            raise _err(cfg.file, "optimizer.extra", f"give a value for {e.name!r}")
        x0.append(min(max(v, e.min), e.max))
        lo.append(e.min)
        hi.append(e.max)
    if not names:
        raise _err(cfg.file, "optimizer.free", "nothing to optimize: name at least one free parameter, or give an [[optimizer.extra]]")
    x0a, loa, hia = (np.array(a, dtype=float) for a in (x0, lo, hi))
    # relative steps: sigma0 = 0.1 perturbs each value by about 10 %; zero-valued ones use 10 % of their range
    scale = np.where(np.abs(x0a) > 1e-9, np.abs(x0a), 0.1 * (hia - loa))
    return Space(names, x0a, scale, loa, hia)


def resolved_run(cfg: Config) -> dict[str, Any]:
    """The configuration a walk of the experiment takes (its model, controller, start set and
    step, resolved by the core), as the parsed TOML of its ``config.resolved.toml``."""
    from reflexgait import _resolved_config

    try:
        return _resolved_config(cfg.model, cfg.controller, cfg.params, cfg.dt)
    except ConfigError as e:
        if str(e).startswith("<dt>: ") and cfg.dt is not None:
            raise _err(cfg.file, "simulation.dt", _strip_candidate(str(e))) from None
        raise


_SIDES, _JOINTS = ("left", "right"), ("ankle", "knee", "hip")
#: The initial-state values an [[optimizer.extra]] may free (the core's `init.` overrides).
INIT_EXTRAS = ("init.forward_speed", *(f"init.{s}.{j}_deg" for s in _SIDES for j in _JOINTS))


def _init_defaults(cfg: Config) -> dict[str, float]:
    # the initial state the start set and the model give (A.5 for the shipped ones); only
    # consulted for extras without a value
    st = resolved_run(cfg)["model"]["initial_state"]
    out = {"init.forward_speed": float(st["forward_speed"])}
    for side in _SIDES:
        for j in _JOINTS:
            out[f"init.{side}.{j}_deg"] = float(st[side][f"{j}_deg"])
    return out


def _strip_candidate(msg: str) -> str:
    # the core names a batch row as "<candidate k>" (or the step as "<dt>"); here the row is the
    # experiment's own start, bounds or step, which the caller names
    for prefix in ("<candidate 0>: ", "<candidate 1>: ", "<candidate 2>: ", "<dt>: dt: ", "<dt>: "):
        if msg.startswith(prefix):
            return msg[len(prefix):]
    return msg


def check_config(cfg: Config, space: Space) -> None:
    """What a first generation would find wrong, found before anything is written: the model, the
    extras' bounds and start against the model's ranges, and every time step against the delays.
    A 1 ms walk at the start, the lower and the upper bounds of every value runs each check the
    core makes when it builds a walk."""
    if len(space.names) == 1:
        # a first step wider than a third of the range puts most first samples on a bound (pycma
        # warns of it), and searches nothing more
        width = float(space.bounds_u()[1][0] - space.bounds_u()[0][0])
        if cfg.sigma0 > 0.33 * width:
            lo_, hi_ = float(space.lo[0]), float(space.hi[0])
            raise _err(cfg.file, "optimizer.sigma0", f"must be at most {0.33 * width:.3g} with one free value: {space.names[0]} ranges over "
                       f"[{lo_:g}, {hi_:g}], {width:.3g} steps of its start value {float(space.x0[0]):g}, and the first samples must fit "
                       f"in it; got {cfg.sigma0:g}")
    rows = [list(map(float, v)) for v in (space.x0, space.lo, space.hi)]

    def walk(dt: float | None) -> None:
        _core.evaluate_batch(cfg.model, cfg.controller, cfg.params, space.names, rows, 1e-3, False, 1, dt)

    try:
        walk(cfg.dt)
    except ConfigError as e:
        msg = _strip_candidate(str(e))
        for i, x in enumerate(cfg.extras):
            if msg.startswith(f"{x.name}:"):
                raise _err(cfg.file, f"optimizer.extra[{i}]", f"[{x.min:g}, {x.max:g}]: {msg}") from None
        if str(e).startswith("<dt>: ") and cfg.dt is not None:
            raise _err(cfg.file, "simulation.dt", msg) from None
        raise
    if cfg.scenarios:
        # each scenario file is read when a walk is built on it: the scenario's own error names it
        _core.evaluate_scenarios(cfg.model, cfg.controller, cfg.params, space.names, rows[:1], list(cfg.scenarios), 1e-3, False, 1, cfg.dt)
    for i, dt in enumerate(cfg.also_dt):
        try:
            walk(dt)
        except ConfigError as e:
            raise _err(cfg.file, f"simulation.also_dt[{i}]", _strip_candidate(str(e))) from None


def _fingerprint(cfg: Config, space: Space) -> dict[str, Any]:
    """What makes a run the same run: the experiment's values as its ``config.resolved.toml``
    has them (every default filled in; its backend aside, which changes no number, and the
    files it names, whose content is compared instead), the values and bounds of the search
    space, and everything the walks read (the model, controller and start set as the core
    resolved them, and the scenarios' text). A checkpoint resumes only under the same
    fingerprint, so the run's own ``config.resolved.toml`` resumes it as its experiment file
    does."""
    values = tomllib.loads(resolved_config_text(cfg, space))
    for k in ("backend", "controller", "model"):
        values.pop(k, None)
    values["objective"].pop("scenarios", None)
    fp = _walks_fingerprint(cfg, space)
    return {"format": 2, **fp, "experiment": values, "terms": [_function_spec(t) if t.kind == "python" else t.spec for t in cfg.terms]}


def _legacy_fingerprint(cfg: Config, space: Space) -> dict[str, Any]:
    """The fingerprint of checkpoints written before ``format`` 2: the experiment file's own
    values, so that a resume of them compares as it did."""
    return {**_walks_fingerprint(cfg, space), "experiment": {k: v for k, v in cfg.raw.items() if k != "backend"}, "terms": [t.spec for t in cfg.terms]}


def _walks_fingerprint(cfg: Config, space: Space) -> dict[str, Any]:
    run = resolved_run(cfg)
    run.pop("run", None)  # the 1 ms probe's duration
    # where the controller file was found depends on the working directory; its text is compared
    if isinstance(run.get("controller"), dict):
        run["controller"].pop("file", None)
    return {
        "names": list(space.names),
        "x0": [float(v) for v in space.x0],
        "lo": [float(v) for v in space.lo],
        "hi": [float(v) for v in space.hi],
        "run": run,
        "scenarios": [text for _, text in cfg.scenarios],
        "also_dt": list(cfg.also_dt),
    }


def _comparable(fp: dict[str, Any]) -> dict[str, Any]:
    """A fingerprint as two are compared: without the generation limit (:func:`_without_limit`),
    and with the controller's text read as TOML, less what moves no walk (comments, and the
    ranges of fixed parameters, which only refuse values: the shipped controllers gained theirs
    after runs were checkpointed with them)."""
    fp = _without_limit(fp)
    run = fp.get("run")
    ctrl = run.get("controller") if isinstance(run, dict) else None
    text = ctrl.get("text") if isinstance(ctrl, dict) else None
    if not isinstance(text, str):
        return fp
    try:
        spec = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return fp
    params = spec.get("params")
    if isinstance(params, dict):
        for p in params.values():
            if isinstance(p, dict) and not p.get("free", False):
                p.pop("min", None)
                p.pop("max", None)
    return {**fp, "run": {**run, "controller": {**ctrl, "text": spec}}}


def _without_limit(fp: dict[str, Any]) -> dict[str, Any]:
    """A fingerprint without the experiment's generation limit, which changes no generation's
    numbers: raised in the file, as by --max-generations, a resume goes on (checkpoints of earlier
    versions hold it in their fingerprints too)."""
    exp = fp.get("experiment")
    if not isinstance(exp, dict) or not isinstance(exp.get("optimizer"), dict) or "max_generations" not in exp["optimizer"]:
        return fp
    return {**fp, "experiment": {**exp, "optimizer": {k: v for k, v in exp["optimizer"].items() if k != "max_generations"}}}


def _differs(a: dict[str, Any], b: dict[str, Any]) -> str:
    what = {"experiment": "the experiment's values", "names": "the free values", "x0": "the start values",
            "lo": "the lower bounds", "hi": "the upper bounds", "run": "the model, controller or start set",
            "scenarios": "the scenarios", "also_dt": "the extra time steps", "terms": "the Python terms"}
    parts = []
    same_names = a.get("names") == b.get("names")
    for k, v in what.items():
        if a.get(k) == b.get(k):
            continue
        if k == "names":
            old, new = list(a.get(k) or []), list(b.get(k) or [])
            paths = [f"+{n}" for n in new if n not in old] + [f"-{n}" for n in old if n not in new]
            paths = paths or ["their order"]
        elif k in ("x0", "lo", "hi"):
            # by name where the names are the same; else the names say it
            paths = [n for n, x, y in zip(b.get("names") or [], a.get(k) or [], b.get(k) or []) if x != y] if same_names else []
        elif k in ("scenarios", "also_dt"):
            paths = []  # a list of texts or steps: which entry moved says little
        else:
            paths = _diff_paths(a.get(k), b.get(k), "")
        shown = ", ".join(paths[:3]) + (f" and {len(paths) - 3} more" if len(paths) > 3 else "")
        parts.append(f"{v} ({shown})" if shown else v)
    return ", ".join(parts) or "the experiment"


def _diff_paths(a: Any, b: Any, at: str) -> list[str]:
    # the key paths where two fingerprints differ, as a TOML file would name them
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for k in sorted(set(a) | set(b), key=str):
            out += _diff_paths(a.get(k), b.get(k), f"{at}.{k}" if at else str(k))
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [p for i, (x, y) in enumerate(zip(a, b)) for p in _diff_paths(x, y, f"{at}[{i}]")]
    return [] if a == b else [at] if at else []


# --------------------------------------------------------------------------- evaluation backends


class LocalBackend:
    """One call into the Rust core per generation, on all cores (or ``threads``)."""

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg

    def evaluate(self, names: list[str], rows: list[list[float]], energy: bool) -> list[list[dict[str, Any]]]:
        """One list per candidate: the nominal walk, then one summary per scenario."""
        c = self.cfg
        return _evaluate(c, names, rows, energy, c.threads)

    def close(self) -> None:
        pass


def _evaluate(c: Config, names: list[str], rows: list[list[float]], energy: bool, threads: int | None) -> list[list[dict[str, Any]]]:
    if not c.scenarios:
        groups = [[s] for s in _core.evaluate_batch(c.model, c.controller, c.params, names, rows, c.duration, energy, threads, c.dt)]
    else:
        scen = [("nominal", "format = 1\n"), *c.scenarios]
        groups = [list(r) for r in _core.evaluate_scenarios(c.model, c.controller, c.params, names, rows, scen, c.duration, energy, threads, c.dt)]
    # the nominal walk again at other time steps: a gait that only exists at one step size is an
    # artefact of the discretization, and scoring it at several keeps the optimizer off it
    for dt in c.also_dt:
        for g, s in zip(groups, _core.evaluate_batch(c.model, c.controller, c.params, names, rows, c.duration, energy, threads, dt)):
            g.append(s)
    return groups


def _portable(c: Config) -> Config:
    """The config without Python callables (user terms stay on the driver)."""
    import copy

    d = copy.copy(c)
    d.terms = [Term(t.kind, t.weight, t.target, t.band, None, t.name) for t in c.terms]
    return d


#: How long the Ray head may take to accept a connection [s]. ray.init itself retries an
#: unreachable head for minutes, and ignores SIGINT while it does.
RAY_CONNECT_TIMEOUT_S = 5.0


def _probe_ray_head(address: str) -> None:
    """Fail within :data:`RAY_CONNECT_TIMEOUT_S` when a HOST:PORT head does not answer."""
    import socket

    host, sep, port = address.rpartition(":")
    if address != "auto" and "//" not in address and not (sep and host and port.isdigit() and 0 < int(port) < 65536):
        # Ray's own words for it are "Invalid address format", with no option named
        raise _err("<arguments>", "address", f"must be HOST:PORT of a Ray head (port 1-65535), 'auto', or a ray://HOST:PORT client address, got {address!r}")
    if not sep or not port.isdigit() or "//" in host:
        return  # "auto", "ray://..." and the like: left to Ray
    try:
        socket.create_connection((host, int(port)), timeout=RAY_CONNECT_TIMEOUT_S).close()
    except OSError as e:
        raise _err("<arguments>", "address", f"no Ray head answers at {address} within {RAY_CONNECT_TIMEOUT_S:g} s ({e.strerror or e})") from None


class RayBackend:
    """Candidates spread over a Ray cluster in chunks; results reassembled in input order."""

    def __init__(self, cfg: Config, address: str | None = None, num_cpus: int | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise _err("<arguments>", "backend", "the Ray backend needs Ray: pip install reflexgait[ray] (or pip install ray)") from None
        if address:
            _probe_ray_head(address)
        self.ray = ray
        self.cfg = cfg
        self._owns = False
        if not ray.is_initialized():
            # ray.init installs handlers of its own for SIGINT and SIGTERM (a SIGTERM then ends the
            # driver with status 15 and a stack dump); the program's own, which stop a run with one
            # line and status 130 or 143, are put back
            handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
            # Ray's own INFO lines ("Started a local Ray instance") are not the run's to print: the
            # run says what it does itself, and --quiet means quiet
            if address:
                ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
            else:
                # started first, so that it sees every process Ray starts
                self._watchdog = _reap_when_gone(os.getpid())
                ray.init(num_cpus=num_cpus or os.cpu_count() or 1, include_dashboard=False, log_to_driver=False,
                         logging_level=logging.WARNING)
            self._owns = True
            for sig, h in handlers.items():
                if h is not None and signal.getsignal(sig) is not h:
                    try:
                        signal.signal(sig, h)
                    except ValueError:  # not the main thread: nothing was installed there either
                        pass

        @ray.remote(num_cpus=1)
        def _chunk(cfg, names, rows, energy):  # type: ignore[no-untyped-def]
            from reflexgait.optimize import _evaluate

            return _evaluate(cfg, names, rows, energy, 1)

        self._chunk = _chunk

    def evaluate(self, names: list[str], rows: list[list[float]], energy: bool) -> list[list[dict[str, Any]]]:
        c = self.cfg
        n_workers = max(1, int(self.ray.cluster_resources().get("CPU", 1)))
        size = max(1, math.ceil(len(rows) / n_workers))
        cfg_ref = self.ray.put(_portable(c))
        futures = [self._chunk.remote(cfg_ref, names, rows[i : i + size], energy) for i in range(0, len(rows), size)]
        out: list[list[dict[str, Any]]] = []
        for part in self.ray.get(futures):
            out.extend(part)
        return out

    def close(self) -> None:
        if self._owns:
            try:
                self.ray.shutdown()
            except Exception:  # noqa: BLE001
                # a shutdown cut into by a signal can fail on Ray's closed pipes; the watchdog below
                # takes what is left, and the error must not replace the one that stopped the run
                pass
        wd = getattr(self, "_watchdog", None)
        if wd is not None:
            wd.kill()
            wd.wait()


#: The watchdog of a local Ray: when the process that started Ray is gone (a SIGKILL gives it no
#: chance to shut Ray down), it kills what Ray started. Ray's own fate-sharing takes the raylet
#: and the GCS down with the driver, but not the agents they started, whose parent is then
#: gone too; so the watchdog keeps a fresh list of the driver's descendants while it lives.
#: psutil remembers each process's start time, so a reused pid is never hit.
_WATCHDOG = r"""
import os, sys, time
import psutil
parent = psutil.Process(int(sys.argv[1]))
me = os.getpid()
seen = {}
def alive():
    try:
        return parent.is_running() and parent.status() != psutil.STATUS_ZOMBIE
    except psutil.Error:
        return False
while alive():
    try:
        for c in parent.children(recursive=True):
            if c.pid != me:
                seen[(c.pid, c.create_time())] = c
    except psutil.Error:
        pass
    time.sleep(0.25)
for c in seen.values():
    try:
        c.kill()
    except psutil.Error:
        pass
"""


def _reap_when_gone(parent: int) -> Any:
    """Start the watchdog over everything ``parent`` starts from now on (Ray's processes)."""
    import subprocess

    import psutil  # Ray brings it (on its own path, which the watchdog is given)

    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(psutil.__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")])}
    # its own session: a Ctrl-C to the terminal's process group is the driver's to handle
    return subprocess.Popen([sys.executable, "-c", _WATCHDOG, str(parent)], start_new_session=True, env=env,
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


# --------------------------------------------------------------------------- the loop


@dataclass
class Result:
    """Outcome of an optimization. ``best_summary`` is the best candidate's summary as it was
    scored; its ``metabolic_energy`` and ``cost_of_transport`` are None unless the objective has
    an energy or a Python term (the metabolic model runs only for those). ``best/summary.json`` is
    of the best's walk re-run as ``simulate`` runs it, energy on."""

    best_x: dict[str, float]
    best_cost: float
    best_summary: dict[str, Any]
    generations: int
    evaluations: int
    diverged: int
    wall_time: float
    stopped: str
    out_dir: Path | None


CHECKPOINT = "checkpoint.pkl"
HISTORY = "history.csv"
BEST_PARAMS = "best_params.toml"


def optimize(
    cfg: Config,
    out_dir: str | os.PathLike[str] | None = None,
    *,
    resume: bool = False,
    callback: Callable[[dict[str, Any]], None] | None = None,
    backend: str | None = None,
    address: str | None = None,
    max_generations: int | None = None,
    force: bool = False,
) -> Result:
    """Run CMA-ES on an experiment.

    Args:
        cfg: The experiment (see :func:`load_config`).
        out_dir: Folder for checkpoints and results; None keeps everything in memory.
        resume: Continue from ``out_dir/checkpoint.pkl`` if it exists; without one, a new run
            starts in a folder that is missing or empty, and a folder that holds files is refused.
        callback: Called with one event dict per generation (and at start and end).
        backend: ``"local"`` or ``"ray"``; overrides the config.
        address: Ray cluster address (``ray`` backend); None starts a local Ray.
        max_generations: Overrides the config's limit (for tests and benchmarks).
        force: Replace a run already in ``out_dir`` (without it, and without ``resume``, a
            folder that holds files is refused). The old run is kept until the new one has
            its first checkpoint, and comes back if the new one fails before that.

    Returns:
        A :class:`Result`. The output folder holds config.resolved.toml, history.csv,
        best_params.toml, best/ (summary and trajectory of the best candidate), convergence.png.

    Raises:
        FileExistsError: If ``out_dir`` holds files and neither ``resume`` (with a checkpoint
            there) nor ``force`` is given, or ``force`` is given for a folder that holds no
            optimization run.
    """
    if not isinstance(cfg, Config):
        raise ConfigError(f"<arguments>: cfg: must be an experiment as load_config or config_from_dict return it, got {_short(cfg)}")
    if out_dir is not None and not isinstance(out_dir, (str, os.PathLike)):
        raise ConfigError(f"<arguments>: out_dir: must be a folder path or None, got {_short(out_dir)}")
    resume, force = flag_arg("resume", resume), flag_arg("force", force)
    if resume and force:
        raise ValueError("--resume continues the run in --out and --force replaces it: give one of them")
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        _settle_interrupted_force(out, callback)
    # a folder without a checkpoint has nothing to resume: what it holds is kept as without
    # resume, but for the hidden temporaries of an interrupted write, which the run clears
    leftovers = out is not None and out.is_dir() and all(p.name.startswith(".") and p.name.endswith(".tmp") for p in out.iterdir())
    if out is None or (resume and ((out / CHECKPOINT).is_file() or leftovers)):
        return _optimize(cfg, out, resume, callback, backend, address, max_generations)
    if not out.is_dir() or leftovers:
        existed = out.exists()
        try:
            return _optimize(cfg, out, resume, callback, backend, address, max_generations)
        except BaseException as e:
            # a run that stops before its first checkpoint (a Python term that raises, Ctrl-C)
            # leaves nothing to resume, and no folder that would refuse the same command again:
            # what it wrote goes, and the folder too if it made it (an empty one given stays);
            # a folder another run holds is that run's
            if not isinstance(e, FolderBusyError) and out.is_dir() and not (out / CHECKPOINT).exists():
                # best effort: the error or interrupt that stopped the run is the one to report
                with contextlib.suppress(OSError):
                    for p in out.iterdir():
                        if p.is_dir() and not p.is_symlink():
                            shutil.rmtree(p, ignore_errors=True)
                        else:
                            p.unlink(missing_ok=True)
                    if not existed:
                        out.rmdir()
            raise
    if resume:
        raise FileExistsError(f"--out {out} holds files but no {CHECKPOINT} to resume; choose another folder, or give --force instead of "
                              "--resume to replace an optimization run there")
    if not force:
        # an optimization writes into its folder as it goes: a run there would be overwritten piecemeal
        hint = f"give {'--resume to continue it, ' if (out / CHECKPOINT).is_file() else ''}--force to replace it, or choose another"
        check_replaceable(out, hint=hint)
    if not any((out / f).exists() for f in (CHECKPOINT, "history.csv", "config.resolved.toml")) or Path(cfg.file).resolve().is_relative_to(out.resolve()):
        raise FileExistsError(f"--out {out} holds files but no optimization run (or this experiment's own file); --force replaces only a run: choose another folder")
    refuse_working_directory(out)
    with _FolderHold(out) as hold:  # a run going on there is not set aside under its feet
        hold.take()
        aside: Path | None = move_aside(out)

    def event(e: dict[str, Any]) -> None:
        nonlocal aside
        if aside is not None and e["event"] == "generation":  # the new run can be resumed now
            shutil.rmtree(aside, ignore_errors=True)
            aside = None
        if callback is not None:
            callback(e)

    try:
        result = _optimize(cfg, out, False, event, backend, address, max_generations)
    except BaseException as e:
        # it failed before its first generation: the old run comes back, unless another run took
        # the new folder meanwhile (whose folder it is then)
        if aside is not None and not isinstance(e, FolderBusyError):
            shutil.rmtree(out, ignore_errors=True)
            os.replace(aside, out)
        raise
    if aside is not None:
        shutil.rmtree(aside, ignore_errors=True)
    return result


class FolderBusyError(FileExistsError):
    """Another optimization holds the output folder."""


class _FolderHold:
    """Hold an optimization's folder while the run works in it: a second optimize into the same
    folder meanwhile (two ``--resume`` of one run, say) is refused, where both would write its
    checkpoint and outputs. An advisory lock on the folder itself (flock), so that no lock file is
    left by a kill; where the system has no flock (Windows), none is taken. :meth:`take` holds the
    folder if it is there and not yet held; the hold ends with the ``with`` block."""

    def __init__(self, out: Path | None) -> None:
        self.out, self.fd = out, None

    def __enter__(self) -> _FolderHold:
        return self

    def take(self) -> None:
        if self.fd is not None or self.out is None or not self.out.is_dir():
            return
        try:
            import fcntl
        except ImportError:
            return
        fd = os.open(self.out, os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise FolderBusyError(f"--out {self.out}: another optimization is running in this folder; wait for it to end, or choose another") from None
        self.fd = fd

    def __exit__(self, *exc: object) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def _generations(n: int) -> str:
    return f"{n} generation{'' if n == 1 else 's'}"


def _settle_interrupted_force(out: Path, callback: Callable[[dict[str, Any]], None] | None) -> None:
    """A ``--force`` killed (SIGKILL, a power cut) before the new run's first checkpoint left the
    old run in a hidden sibling (:func:`~reflexgait.io.move_aside`): it comes back, as it would
    have had the new run failed in the process. Once the new run has a checkpoint the old one was
    replaced, and its copy goes. A sibling whose process still runs is that process's to settle
    (:func:`~reflexgait.io.stale_siblings`)."""
    for old in [p for p, kind in stale_siblings(out) if kind == "old" and p.is_dir()]:
        # both held while they are looked at: another optimize settling the same copy, or a run
        # started in the folder since, is left to itself
        with _FolderHold(old) as held_old, _FolderHold(out) as held_out:
            try:
                held_old.take()
                held_out.take()
            except FolderBusyError:
                return
            if not old.is_dir():
                continue  # settled by another optimize before the hold
            if (out / CHECKPOINT).is_file():
                shutil.rmtree(old, ignore_errors=True)
                continue
            if out.exists() and not (out.is_dir() and all(p.name.startswith(".") for p in out.iterdir())):
                continue  # a folder of the user's making since: not ours to replace
            # what the new run left before its first checkpoint is nothing to resume
            if out.exists():
                shutil.rmtree(out)
            os.replace(old, out)
        message = f"an earlier --force into {out} stopped before its first checkpoint: the run it was to replace is back"
        if callback is not None:
            callback({"event": "note", "message": message})
        else:
            warnings.warn(message, UserWarning, stacklevel=3)
        return


def _held(run: Callable[..., Result]) -> Callable[..., Result]:
    """``run(hold, cfg, out, ...)`` called as ``run(cfg, out, ...)``, with ``out`` held by ``hold``
    (:class:`_FolderHold`) until it returns."""

    @functools.wraps(run)
    def held(cfg: Config, out: Path | None, *args: Any) -> Result:
        with _FolderHold(out) as hold:
            return run(hold, cfg, out, *args)

    return held


@_held
def _optimize(
    hold: _FolderHold,
    cfg: Config,
    out: Path | None,
    resume: bool,
    callback: Callable[[dict[str, Any]], None] | None,
    backend: str | None,
    address: str | None,
    max_generations: int | None,
) -> Result:
    import cma

    space = make_space(cfg)
    kind = backend or cfg.backend
    if address is not None and kind != "ray":
        raise _err("<arguments>", "address", "a Ray cluster's address needs the Ray backend (--backend ray)")
    # everything that can refuse the experiment comes before its folder is made
    check_config(cfg, space)
    fingerprint = _fingerprint(cfg, space)
    state: dict[str, Any] | None = None
    ck = out / CHECKPOINT if out is not None else None
    # a folder that is there is held before its checkpoint is read: a run going on there is
    # refused as such, not by what its checkpoint says in the middle of a write
    hold.take()
    if resume and ck is not None and ck.exists():
        state = _read_checkpoint(ck)
        old = state.get("fingerprint")
        if old is None:
            # a checkpoint of an earlier version: the same experiment is the same TOML data (a
            # comment or a blank line may change)
            if state.get("names") != space.names or not _same_toml(state.get("config_text"), cfg.text):
                raise _err(cfg.file, "", f"{ck} belongs to a different experiment; remove it or use another --out")
            state["fingerprint"] = fingerprint  # checked from the next resume on
        elif _comparable(old) != _comparable(fingerprint):
            now = fingerprint if old.get("format") == 2 else _legacy_fingerprint(cfg, space)
            if _comparable(old) != _comparable(now):
                raise _err(cfg.file, "", f"{ck} belongs to a different experiment ({_differs(_comparable(old), _comparable(now))} changed since it was "
                           "written); remove it or use another --out")
            state["fingerprint"] = fingerprint  # an earlier version's, of the same experiment
    # the metabolic model costs about an eighth of a walk: it runs where a term may read it (a
    # Python term gets the whole summary, cost of transport included)
    energy = any(t.kind in ("energy", "python") for t in cfg.terms)
    be: LocalBackend | RayBackend = RayBackend(cfg, address or cfg.address) if kind == "ray" else LocalBackend(cfg)
    if out is not None:
        make_dir(out)
        # the run writes into the folder: one the system will not let it write is refused now,
        # not after a generation's walks at its first checkpoint
        check_writable(out, "--out", inside=True)
    try:
        hold.take()  # a folder made now
    except BaseException:
        be.close()
        raise
    limit = max_generations if max_generations is not None else cfg.max_generations
    emit = callback or (lambda e: None)
    if resume and state is None:
        emit({"event": "note", "message": f"nothing to resume: no {CHECKPOINT} in {out}; starting a new run"})
    if out is not None:
        for tmp in out.glob(".*.tmp"):
            # left by a write that a kill interrupted (atomic writes go through a hidden sibling:
            # a file, or a folder for best/); this run owns the folder, so none is another's
            if tmp.is_dir():
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                tmp.unlink(missing_ok=True)
    if state is None:
        opts = cma.CMAOptions()
        opts.set({"seed": cfg.seed, "popsize": cfg.popsize, "bounds": space.bounds_u(), "verbose": -9, "verb_log": 0, "verb_disp": 0, "tolfun": 1e-11, "tolx": 1e-12})
        # pycma samples from numpy's global generator unless given one: a generator of its own,
        # seeded as pycma seeds the global one, draws the same numbers, is pickled with the
        # strategy, and is not moved by a Python term or a callback that draws from numpy (with
        # the global one a resumed run sampled from a pickled copy and parted from an
        # uninterrupted run that such code had moved)
        opts.set({"randn": np.random.RandomState(cfg.seed).randn})
        if len(space.names) == 1:
            # pycma caps a bounded search's step at a third of the range, and in one dimension that
            # cap fails ("not yet initialized (dimension needed)") whenever the step reaches it,
            # at the start or in any later generation; the bounds alone keep the samples in range
            opts.set({"maxstd": np.inf})
        try:
            es = cma.CMAEvolutionStrategy(np.zeros(len(space.names)), cfg.sigma0, opts)
        except ValueError as e:
            be.close()
            raise _err(cfg.file, "optimizer", f"CMA-ES cannot start with these values and bounds (sigma0 {cfg.sigma0:g}): {e}") from None
        # numpy's global generator, seeded as pycma seeded it with its own sampling from it:
        # a Python term that draws from numpy repeats its draws from run to run, and the
        # checkpoint carries the generator's state, so a resumed run's terms draw on as an
        # uninterrupted run's (a callback's draws after a generation's checkpoint are not in it)
        np.random.seed(cfg.seed)
        state = {
            "es": es,
            "user_rng": np.random.get_state(),
            "generation": 0,
            "evaluations": 0,
            "diverged": 0,
            "elapsed": 0.0,
            "best_cost": math.inf,
            "best_u": None,
            "best_summary": None,
            "history": [],
            "names": space.names,
            "config_text": cfg.text,
            "fingerprint": fingerprint,
            "stopped": "",
        }
    es = state["es"]
    # a checkpoint of an earlier version holds the global generator's state as "rng", which its
    # strategy's sampler is bound to a pickled copy of, going on as it would have
    user_rng = state.get("user_rng", state.get("rng"))
    try:
        if not hasattr(es, "ask") or not hasattr(es, "tell"):
            raise TypeError(f"its strategy is a {type(es).__name__}")
        if user_rng is not None:
            np.random.set_state(user_rng)
    except (TypeError, ValueError) as e:
        be.close()
        raise _err(str(ck), "", f"not a usable checkpoint ({str(e)[:120]}); remove it to start over") from None
    # the run as it goes on, resumed too: the command line's limit, backend and address, which
    # override the experiment's, are what a rerun of this file must take (a cluster's address only
    # with the Ray backend, which alone used it). Written with each checkpoint, after it: a run
    # killed before its first leaves no file that would refuse the same command again, and a
    # resume that runs no generation (one with a lower limit) leaves the folder's record as it was
    used = replace(cfg, max_generations=limit, backend=kind, address=(address or cfg.address) if kind == "ray" else None)
    if out is not None and state["generation"] > 0:
        # a kill between the checkpoint and the files written after it: the history is the
        # checkpoint's, and a record that never came is written (one there is left as it is)
        _write_history(out / HISTORY, state["history"])
        if not (out / "config.resolved.toml").is_file():
            atomic_write_text(out / "config.resolved.toml", resolved_config_text(used, space))
    if state["stopped"] and state["generation"] > 0:
        emit({"event": "note", "message": f"the run stopped ({state['stopped']}) after {_generations(state['generation'])}: nothing to add"})
    elif state["generation"] >= limit and state["generation"] > 0:
        emit({"event": "note", "message": f"the run has {_generations(state['generation'])}, as many as the limit of {limit} or more: "
              "nothing to add (a higher --max-generations goes on)"})
    emit({"event": "start", "generation": state["generation"], "parameters": len(space.names), "popsize": cfg.popsize, "backend": kind, "resumed": state["generation"] > 0})

    try:
        while state["generation"] < limit and not state["stopped"]:
            _fault_point("generation", state["generation"] + 1)
            t0 = time.perf_counter()
            us = es.ask()
            rows = [list(map(float, space.to_x(u))) for u in us]
            groups = be.evaluate(space.names, rows, energy)
            # nominal walk first, then each scenario: the candidate's cost is the mean staged cost
            costs = [float(np.mean([cost(s, cfg) for s in g])) for g in groups]
            summaries = [g[0] for g in groups]
            n_div = sum(1 for g in groups if any(s.get("fall_reason") == "diverged" for s in g))
            es.tell(us, costs)
            state["generation"] += 1
            state["evaluations"] += len(rows)
            state["diverged"] += n_div
            i = int(np.argmin(costs))
            if costs[i] < state["best_cost"]:
                state["best_cost"] = costs[i]
                state["best_u"] = np.array(us[i], dtype=float)
                state["best_summary"] = summaries[i]
            state["elapsed"] += time.perf_counter() - t0
            row = {
                "generation": state["generation"],
                "best": state["best_cost"],
                "mean": float(np.mean(costs)),
                "sigma": float(es.sigma),
                "evaluations": state["evaluations"],
                "seconds": state["elapsed"],
                "diverged": n_div,
                "gen_best": costs[i],
            }
            state["history"].append(row)
            bs = state["best_summary"]
            if cfg.stop_walk_duration is not None and bs is not None and bs["walked"] and bs["sim_time"] >= cfg.stop_walk_duration - 1e-9:
                speed_terms = [t for t in cfg.terms if t.kind == "speed"]
                tol = cfg.stop_speed_tol if cfg.stop_speed_tol is not None else math.inf
                if all(abs(bs["mean_speed"] - t.target) <= tol for t in speed_terms if t.target is not None):
                    state["stopped"] = "target reached"
            if not state["stopped"] and es.stop():
                state["stopped"] = "cma: " + ", ".join(es.stop().keys())
            if out is not None:
                # the checkpoint first: from the first one on, a kill leaves a run to resume, and
                # a resume rewrites the history and the record from it
                state["user_rng"] = np.random.get_state()
                atomic_write_bytes(out / CHECKPOINT, pickle.dumps(state))
                _fault_point("checkpoint-only", state["generation"])
                _write_history(out / HISTORY, state["history"])
                atomic_write_text(out / "config.resolved.toml", resolved_config_text(used, space))
                _fault_point("checkpoint", state["generation"])
            emit({"event": "generation", **row, "best_speed": bs["mean_speed"] if bs else None, "best_walked": bool(bs and bs["walked"])})
    finally:
        be.close()

    best_x = dict(zip(space.names, map(float, space.to_x(state["best_u"])))) if state["best_u"] is not None else {}
    result = Result(
        best_x=best_x,
        best_cost=state["best_cost"],
        best_summary=state["best_summary"] or {},
        generations=state["generation"],
        evaluations=state["evaluations"],
        diverged=state["diverged"],
        wall_time=state["elapsed"],
        stopped=state["stopped"] or "max_generations",
        out_dir=out,
    )
    if out is not None and best_x:
        write_outputs(cfg, result)
    emit({"event": "end", "generations": result.generations, "evaluations": result.evaluations, "best": result.best_cost, "seconds": result.wall_time, "stopped": result.stopped, "diverged": result.diverged})
    return result


CHECKPOINT_KEYS = ("es", "generation", "evaluations", "names", "config_text")

#: Fault injection for the resume tests: ``REFLEXGAIT_FAULT=checkpoint:N`` kills the process with
#: SIGKILL right after the checkpoint of generation N is on disk (with the history and the record
#: beside it), ``checkpoint-only:N`` right after the checkpoint and before those two,
#: ``generation:N`` as generation N starts (``generation:1``: before any checkpoint),
#: at a known point instead of one a test guesses with a clock.
FAULT_ENV = "REFLEXGAIT_FAULT"


def _fault_point(name: str, n: int) -> None:
    if os.environ.get(FAULT_ENV) == f"{name}:{n}":
        os.kill(os.getpid(), signal.SIGKILL)


def _read_checkpoint(ck: Path) -> dict[str, Any]:
    """The state saved by a previous run, or a ConfigError naming the file.

    Checkpoints are pickles because pycma's strategy object is one; only checkpoints this
    program wrote into its own output folder are read.
    """
    try:
        with open(ck, "rb") as f:
            state = pickle.load(f)
    except OSError as e:
        raise _err(str(ck), "", f"cannot read: {e.strerror or e}") from None
    except Exception as e:  # a truncated or foreign file can fail inside pickle in many ways
        raise _err(str(ck), "", f"not a readable checkpoint ({type(e).__name__}: {_short(str(e), 120)}); remove it to start over") from None
    if not isinstance(state, dict) or any(k not in state for k in CHECKPOINT_KEYS):
        raise _err(str(ck), "", f"not a reflexgait checkpoint (expected the keys {', '.join(CHECKPOINT_KEYS)}); remove it to start over")
    # a checkpoint edited by hand, or damaged in a way pickle does not notice
    counts = ("generation", "evaluations", "diverged")
    if any(not isinstance(state.get(k, 0), int) or isinstance(state.get(k, 0), bool) or state.get(k, 0) < 0 for k in counts) or not (
        isinstance(state["names"], list) and all(isinstance(n, str) for n in state["names"])
        and isinstance(state.get("history", []), list) and isinstance(state.get("elapsed", 0.0), (int, float))
    ):
        raise _err(str(ck), "", "not a usable checkpoint (its counts, names or history are not what a run writes); remove it to start over")
    return state


def _write_history(path: Path, rows: list[dict[str, Any]]) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = ["generation", "best", "mean", "sigma", "evaluations", "seconds", "diverged"]
    w.writerow(cols)
    for r in rows:
        w.writerow([r["generation"]] + [f"{r[c]:.10g}" for c in cols[1:4]] + [r["evaluations"], f"{r['seconds']:.3f}", r["diverged"]])
    atomic_write_text(path, buf.getvalue())


def params_toml(cfg: Config, result: Result, description: str | None = None) -> str:
    """A parameter file that ``reflexgait simulate --params`` accepts, with its provenance."""
    values = {d["name"]: d["value"] for d in _core.controller_params(cfg.controller, cfg.params)}
    init = {}
    for k, v in result.best_x.items():
        if k.startswith("init."):
            init[k] = v
        else:
            values[k] = v
    s = result.best_summary
    provenance = {
        "model": cfg.model or "built-in gh2010",
        "config": Path(cfg.file).name,
        "seed": cfg.seed,
        "generations": result.generations,
        "evaluations": result.evaluations,
        "wall_time_s": round(result.wall_time, 1),
        # as the experiment names them (its paths are relative to it)
        "start_params": cfg.raw.get("controller", {}).get("params") or cfg.params or "default",
        "best_cost": float(f"{result.best_cost:.6g}"),
        "eval_duration_s": cfg.duration,
        "eval_mean_speed": round(float(s.get("mean_speed", float("nan"))), 4),
    }
    controller = controller_name(cfg.controller)
    if controller != cfg.controller:
        provenance["controller_file"] = cfg.raw.get("controller", {}).get("name") or cfg.controller
    # initial-state values found together with the gains come last
    return _core.params_file(
        controller,
        list(values.items()) + list(init.items()),
        run_dt(cfg),
        description or _describe(s),
        provenance,
        "Optimized with reflexgait optimize (CMA-ES); provenance below.",
    )


def controller_name(controller: str) -> str:
    """The name a parameter file records: a shipped controller's name, or the ``name`` inside a
    controller file, which is what the core matches a set's ``controller`` against (a set
    found with ``myctrl.toml`` runs with ``--controller myctrl.toml``)."""
    if controller in _core.builtin_controllers():
        return controller
    try:
        with open(controller, "rb") as fh:
            name = tomllib.load(fh).get("name")
    except (OSError, tomllib.TOMLDecodeError):
        return controller
    return name if isinstance(name, str) else controller


def step_of(model: str | None, controller: str, params: str | None) -> float:
    """The time step a walk with these inputs takes: the parameter set's, else the model's."""
    from reflexgait import _resolved_config

    return float(_resolved_config(model, controller, params)["run"]["dt"])


def run_dt(cfg: Config) -> float:
    """The time step the experiment's walks take: its own, else its parameter set's or model's."""
    return cfg.dt if cfg.dt is not None else step_of(cfg.model, cfg.controller, cfg.params)


def _describe(s: dict[str, Any]) -> str:
    if not s:
        return "optimized"
    return f"optimized; {'walks' if s.get('walked') else 'falls'} at {s.get('mean_speed', 0):.2f} m/s in evaluation"


def _function_spec(t: Term) -> str:
    """A Python term as its module's file and the attribute (`/abs/terms.py:f`), which loads from
    anywhere; a name registered through user_terms, or a module without a file, as given."""
    return f"{t.source}:{t.spec.rpartition(':')[2]}" if t.source else t.spec


def _toml_str(v: str) -> str:
    return json.dumps(v)  # a TOML basic string is a JSON string for every path and name here


def _real(v: float) -> str:
    # a value set through the API may be a numpy scalar, whose repr is no TOML
    return repr(float(v))


def resolved_config_text(cfg: Config, space: Space) -> str:
    """The experiment with every default filled in and every path absolute, as TOML: the file
    ``reflexgait optimize`` reads back to repeat the run (Python terms named through
    ``user_terms`` need them again)."""
    absolute = lambda v: str(Path(v).resolve()) if _is_path(v) else v  # noqa: E731
    out = ["# Fully resolved experiment: every default filled in, every path absolute.", "format = 1", "", "[controller]",
           f"name = {_toml_str(absolute(cfg.controller))}"]
    if cfg.params:
        out.append(f"params = {_toml_str(absolute(cfg.params))}")
    out += ["", "[model]", f"dir = {_toml_str(str(Path(cfg.model).resolve()) if cfg.model else '')}", "", "[simulation]",
            f"duration = {_real(cfg.duration)}"]
    # the step the walks took, also where it came from the start set or the model, so a start
    # set edited later does not change what the resolved experiment repeats
    out.append(f"dt = {_real(run_dt(cfg))}")
    if cfg.also_dt:
        out.append("also_dt = [" + ", ".join(_real(v) for v in cfg.also_dt) + "]")
    out += ["", "[objective]", f'stage = "{cfg.stage}"']
    if cfg.scenarios:
        out.append("scenarios = [" + ", ".join(_toml_str(str(Path(p).resolve())) for p, _ in cfg.scenarios) + "]")
    for t in cfg.terms:
        out += ["", "[[objective.term]]", f'kind = "{t.kind}"', f"weight = {_real(t.weight)}", f"name = {_toml_str(t.name)}"]
        if t.target is not None:
            out += [f"target = {_real(t.target)}", f"band = {_real(t.band)}"]
        if t.kind == "python":
            out.append(f"function = {_toml_str(_function_spec(t))}")
    out += ["", "[optimizer]", f"popsize = {cfg.popsize}", f"sigma0 = {_real(cfg.sigma0)}", f"max_generations = {cfg.max_generations}", f"seed = {cfg.seed}"]
    out.append("free = [" + ", ".join(f'"{n}"' for n in space.names if not n.startswith("init.")) + "]")
    if cfg.stop_walk_duration is not None:
        out.append(f"stop_walk_duration = {_real(cfg.stop_walk_duration)}")
    if cfg.stop_speed_tol is not None:
        out.append(f"stop_speed_tol = {_real(cfg.stop_speed_tol)}")
    for e in cfg.extras:
        out += ["", "[[optimizer.extra]]", f'name = "{e.name}"', f"min = {_real(e.min)}", f"max = {_real(e.max)}"]
        if e.value is not None:
            out.append(f"value = {_real(e.value)}")
    out += ["", "[backend]", f'kind = "{cfg.backend}"', f"threads = {cfg.threads or 0}"]
    if cfg.address:
        out.append(f"address = {_toml_str(cfg.address)}")
    return "\n".join(out) + "\n"


def write_outputs(cfg: Config, result: Result) -> None:
    """best_params.toml, the best candidate's run folder and the convergence plot."""
    import reflexgait

    assert result.out_dir is not None
    out = result.out_dir
    atomic_write_text(out / BEST_PARAMS, params_toml(cfg, result))
    overrides = dict(result.best_x)
    sim = reflexgait.simulate(controller=cfg.controller, params=cfg.params, duration=cfg.duration, model=cfg.model, overrides=overrides, dt=cfg.dt)
    sim.save(out / "best", force=True)
    plot_convergence(out / HISTORY, out / "convergence.png")


def plot_convergence(history_csv: Path, png: Path) -> None:
    """Best and mean cost per generation, log scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(history_csv) as f:
        rows = list(csv.DictReader(f))
    g = [int(r["generation"]) for r in rows]
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    ax.semilogy(g, [max(float(r["best"]), 1e-6) for r in rows], label="best")
    ax.semilogy(g, [max(float(r["mean"]), 1e-6) for r in rows], label="mean", alpha=0.6)
    # a walk that falls costs at least this; a candidate's cost is the mean over its walks (the
    # nominal one, scenarios, also_dt), so one that falls in some of them can lie below
    ax.axhline(FALL_BASE, color="grey", lw=0.8, ls="--", label="a walk that falls costs above")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_xlabel("generation")
    ax.set_ylabel("cost")
    ax.legend()
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    atomic_write_bytes(png, buf.getvalue())


def progress_line(e: dict[str, Any], limit: int) -> str:
    """One human line per generation event."""
    spd = e.get("best_speed")
    return (
        f"gen {e['generation']:4d}/{limit}  best {e['best']:10.4f}  mean {e['mean']:10.3f}  "
        f"sigma {e['sigma']:.3g}  evals {e['evaluations']}  {e['seconds']:.1f} s"
        + (f"  best walks at {spd:.3f} m/s" if e.get("best_walked") and spd is not None else "")
        + (f"  ({e['diverged']} diverged)" if e.get("diverged") else "")
    )


def print_event(e: dict[str, Any], limit: int, as_json: bool, quiet: bool) -> None:
    """The CLI's rendering of events: NDJSON to stdout, or one line per generation to stderr."""
    # lines, not a tqdm bar: each generation's best cost, sigma and speed are the search's record,
    # read back afterwards (as CMA-ES tools print them), and a bar would overwrite them
    if as_json:
        print(json.dumps(e), flush=True)
    elif not quiet and e["event"] == "generation":
        print(progress_line(e, limit), file=sys.stderr, flush=True)
    elif not quiet and e["event"] == "note":
        print(e["message"], file=sys.stderr, flush=True)
    elif not quiet and e["event"] == "end":
        print(f"done: {e['stopped']} after {e['generations']} generations, {e['evaluations']} evaluations, {e['seconds']:.1f} s", file=sys.stderr, flush=True)
