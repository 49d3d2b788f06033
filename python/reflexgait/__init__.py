"""reflexgait: the Geyer & Herr 2010 neuromuscular reflex walking model.

The simulation runs in a compiled Rust core (:mod:`reflexgait._core`); this package adds
the Python API, file output and the ``reflexgait`` command line.

Example:
    >>> import reflexgait
    >>> result = reflexgait.simulate(duration=2.0)
    >>> {"walked", "distance", "mean_speed"} <= result.summary.keys()
    True
    >>> result.trajectory["time"].shape == result.trajectory["x_com"].shape
    True
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import warnings
from collections.abc import Iterator, Mapping
from importlib import metadata as _metadata
from pathlib import Path
from typing import Any

import numpy as np

from reflexgait._toml import tomllib

from reflexgait import _core
from reflexgait._core import ConfigError
from reflexgait.io import TrajectoryWriter, atomic_dir, atomic_write_text, flag_arg, is_real, json_safe
from reflexgait.io import short_repr as _short

__all__ = [
    "ConfigError",
    "NOTES",
    "BUILD",
    "BuildWarning",
    "OwnValuesWarning",
    "PartialSetWarning",
    "StepWarning",
    "ExportWarning",
    "ReferenceWarning",
    "SimResult",
    "simulate",
    "simulate_batch",
    "BatchResult",
    "rerun",
    "simulate_to",
    "list_controllers",
    "list_params",
    "default_params",
    "free_params",
    "list_scenarios",
    "__version__",
]

try:
    __version__: str = _metadata.version("reflexgait")
except _metadata.PackageNotFoundError:  # running from a source tree without an install
    __version__ = "0.0.0+unknown"

StrPath = str | os.PathLike[str]

#: File names written by :meth:`SimResult.save`.
SUMMARY_FILE = "summary.json"
TRAJECTORY_CSV = "trajectory.csv"
TRAJECTORY_NPZ = "trajectory.npz"
CONFIG_FILE = "config.resolved.toml"


class SimResult:
    """Outcome of one simulated walk.

    Attributes:
        summary: Scalar gait measures: ``walked`` (bool), ``fall_reason`` (None while
            walking; ``hip_below_threshold``, ``trunk_pitch_limit``, ``airborne`` (no foot on
            the ground for 1 s), ``diverged`` or ``interrupted``),
            ``sim_time`` [s], ``distance`` [m], ``mean_speed`` [m/s], ``steps``,
            ``step_length`` [m], ``cadence``, ``stance_fraction``, and possibly more.
        trajectory: Channel name -> 1-D float64 array of shape ``(n_samples,)``, in the
            core's channel order (``time`` first), or None if the run was not recorded.
        config: The fully resolved configuration (model, controller, parameters) as TOML text;
            saving it next to the outputs makes the run reproducible.
    """

    __slots__ = ("summary", "trajectory", "config")

    def __init__(
        self,
        summary: dict[str, Any],
        trajectory: Mapping[str, Any] | None,
        config: str,
    ) -> None:
        self.summary: dict[str, Any] = dict(summary)
        self.trajectory: dict[str, np.ndarray] | None = (
            None
            if trajectory is None
            else {str(k): np.ascontiguousarray(v, dtype=np.float64).reshape(-1) for k, v in trajectory.items()}
        )
        self.config: str = config

    def __repr__(self) -> str:
        n = 0 if not self.trajectory else len(next(iter(self.trajectory.values())))
        s = self.summary
        return (
            f"SimResult(walked={s.get('walked')!r}, sim_time={s.get('sim_time')!r}, "
            f"distance={s.get('distance')!r}, samples={n})"
        )

    def save(self, out_dir: StrPath, *, force: bool = False) -> Path:
        """Write the result to ``out_dir`` as a run folder, written whole (into a temporary
        sibling that then takes its place), so no file of another run stays beside it.

        Files:

        - ``summary.json``: :attr:`summary`; non-finite numbers become ``null``.
        - ``trajectory.csv``: a header row of channel names, then one row per sample (``%.9g``).
        - ``trajectory.npz``: one array per channel, same names and order as the CSV.
        - ``config.resolved.toml``: :attr:`config`.

        The two trajectory files are skipped when the run was not recorded.

        Args:
            out_dir: Output directory; created if needed.
            force: Replace a folder that already holds files (an earlier run's, say).

        Returns:
            ``out_dir`` as a :class:`~pathlib.Path`.

        Raises:
            FileExistsError: If ``out_dir`` holds files and ``force`` is false.
            OSError: If the directory or a file cannot be written.
        """
        with atomic_dir(out_dir, force=force, flag="out_dir", hint="give force=True to replace the folder whole, or choose another") as tmp:
            self._write(tmp)
        return Path(out_dir)

    def _write(self, out: Path) -> None:
        """The run's files into the folder ``out`` (a fresh one: the callers' atomic_dir)."""

        # summary and resolved config
        text = json.dumps(json_safe(self.summary), indent=2, allow_nan=False) + "\n"
        atomic_write_text(out / SUMMARY_FILE, text)
        atomic_write_text(out / CONFIG_FILE, self.config if self.config.endswith("\n") else self.config + "\n")

        # trajectory, one column / member per channel (the writer a streamed walk uses too)
        if self.trajectory is not None:
            with TrajectoryWriter(out, TRAJECTORY_CSV, TRAJECTORY_NPZ) as w:
                w.append(self.trajectory)


def simulate(
    controller: str | None = None,
    params: str | os.PathLike[str] | Mapping[str, float] | None = None,
    duration: float = 10.0,
    model: StrPath | None = None,
    *,
    overrides: Mapping[str, float] | None = None,
    dt: float | None = None,
    record: bool = True,
    terrain: str | None = None,
    scenario: StrPath | None = None,
) -> SimResult:
    """Simulate the reflex walker from its initial state for ``duration`` seconds.

    The run stops early if the model falls; ``summary["walked"]`` tells which.

    Args:
        controller: A shipped controller name (see :func:`list_controllers`) or the path
            of a controller TOML file. None: the shipped controller a params file names in its
            ``controller`` key, else ``gh2010``.
        params: Parameter values for the controller's free values. One of: None (a shipped
            controller's default set, see :func:`default_params`; a controller file's own
            ``[params]`` values, unless it is a shipped controller word for word); the name
            of a shipped set (see :func:`list_params`); the path of a params TOML file (a
            string containing ``/`` or ending in ``.toml``, or a path object); or a mapping
            parameter name -> value applied on top of what None gives.
        duration: Simulated time [s], in [1e-6, 1e5]; rounded to a whole number of steps, at
            least one.
        model: Model directory (holding ``segments.toml``, ``muscles.toml`` and the other files
            of ``models/gh2010``); None for the built-in gh2010 model.
        overrides: Parameter name -> value applied last, on top of ``params``: a controller
            parameter, an ``init.*`` value, or a model file's number as ``model.<file>.<key>``
            (``model.muscles.ta.f_max``; docs/model.md).
        dt: Integration time step [s]; None for the step the parameter set was found at
            (its ``dt``), else the model's (a :class:`StepWarning` says when the set's step
            replaces a model folder's own).
        record: Record the trajectory. With False only the summary is computed, which is
            faster, and :attr:`SimResult.trajectory` is None.
        terrain: A CSV ground profile (x,y in m) replacing the model's; None keeps it.
        scenario: A scenario TOML file (terrain features, pushes, sensor noise, extra
            delay; see docs/scenarios.md); None for none.

    Returns:
        The :class:`SimResult`.

    Raises:
        ConfigError: If a name, file or value is rejected, including an argument of the
            wrong type (it is both a :class:`ValueError` and a :class:`TypeError`); the
            message names the file or argument, the key path and the allowed range.
        FileNotFoundError: If a given model directory, controller file or params file does not exist.
    """
    flag_arg("record", record)
    args = _walk_args(controller, params, duration, model, overrides, dt, terrain, scenario)
    with _named_as_given(params, overrides):
        summary, trajectory, config = _core.simulate(*args[:5], bool(record), *args[5:])
    _note_step(args, config)
    return SimResult(summary, trajectory if record else None, config)


@contextlib.contextmanager
def _named_as_given(params: object, overrides: object) -> Iterator[None]:
    """The core gets a ``params`` mapping merged with ``overrides`` and names a bad value of
    either ``<overrides>``: name the argument the user put it in."""
    try:
        yield
    except ConfigError as exc:
        if str(exc).startswith("<dt>: "):
            # the core's name for a step it was given: here, the dt argument
            raise ConfigError("<arguments>: " + str(exc)[len("<dt>: "):]) from None
        m = re.match(r"<overrides>: ([^:]+):", str(exc))
        if m and isinstance(params, Mapping) and m.group(1) in params and not (isinstance(overrides, Mapping) and m.group(1) in overrides):
            raise ConfigError("<params>" + str(exc)[len("<overrides>"):]) from None
        raise


class OwnValuesWarning(UserWarning):
    """A controller file keeps a shipped controller's ``name`` but differs from it: without
    ``params`` it walks with its own ``[params]`` values, not the shipped default set."""


def _note_own_values(path: str, stacklevel: int) -> None:
    """Warn when an edited copy of a shipped controller walks with its own values (the core words it)."""
    msg = _core.own_values_note(path)
    if msg:
        warnings.warn(msg, OwnValuesWarning, stacklevel=stacklevel)


class PartialSetWarning(UserWarning):
    """A parameter file sets only some free values and names no ``base``: the rest are the
    controller file's own values (the paper's), not the default set's."""


def _note_partial_set(path: str, controller: str) -> None:
    """Warn when a hand-written set leaves free values to the controller file, which a user who
    means "the default with these changes" would not expect (the core words it, for the CLI and
    the web viewer alike)."""
    try:
        msg = _core.partial_set_note(controller, path)
    except ConfigError:
        return  # the controller's own error comes when it is loaded
    if msg:
        warnings.warn(msg, PartialSetWarning, stacklevel=4)


class StepWarning(UserWarning):
    """A model folder's own time step gives way to the step its parameter set was found at (the
    set's ``dt``, which ``params`` brings along): say so, since the model file reads otherwise."""


class ExportWarning(UserWarning):
    """A static site is written without something the page would show (the human reference
    bands, when no human data folder is found)."""


class ReferenceWarning(UserWarning):
    """A human reference table is read, but a curve of it looks like another unit than the one
    its column names (a GRF in N/kg where body weights are meant, angles in radians)."""


class BuildWarning(UserWarning):
    """A run is made again on another build than the one that wrote its record: the same values
    walk bitwise alike on one build, and a change of the core's code or of its locked libraries
    (``libm``'s last bits) may move them."""


#: This build's identity: the version and a hash of the core's sources and locked dependencies.
#: Every run's ``config.resolved.toml`` records it (``[run] build``).
BUILD: str = _core.BUILD

#: The library's notes: what a walk (or an export) takes from where a user might not expect it.
NOTES: tuple[type[Warning], ...] = (OwnValuesWarning, PartialSetWarning, StepWarning, ExportWarning, ReferenceWarning, BuildWarning)


def _resolved_config(model: str | None, controller: str, params: str | None, dt: float | None = None) -> dict[str, Any]:
    """The configuration a walk with these inputs takes, as the core resolves it (the parsed TOML of
    its ``config.resolved.toml``): a 1 ms walk, which builds and checks everything a walk reads."""
    _, _, text = _core.simulate(model, controller, params, None, 1e-3, False, dt)
    return tomllib.loads(text)


def _run_table(config: str) -> dict[str, Any]:
    """The ``[run]`` table of a run's resolved configuration, parsed alone: the configuration
    holds the terrain's points, and Python's TOML parser took a minute over a profile of a
    million. ``[run]``'s own values are one line each, so the next line that opens with ``[``
    begins the next table (the controller's text before it is a multi-line string, read from
    its own line ``[run]`` on only if that text held one)."""
    start = config.find("\n[run]\n")
    if start < 0:
        return tomllib.loads(config).get("run", {})
    end = config.find("\n[", start + 1)
    return tomllib.loads(config[start:] if end < 0 else config[start:end]).get("run", {})


def _note_step(args: tuple[Any, ...], config: str) -> None:
    """Warn when the parameter set's step replaced a step the model folder gives otherwise: the
    walk's own resolved configuration says which step it took (``args`` as :func:`_walk_args`
    returns them)."""
    model, dt = args[0], args[5]
    if model is None or dt is not None:
        return  # the built-in model's step is the shipped sets', or the step was chosen
    try:
        with open(Path(model) / "simulation.toml", "rb") as fh:
            own = tomllib.load(fh).get("dt")
        taken = _run_table(config)["dt"]
    except (OSError, ValueError, KeyError, TypeError):
        return
    if isinstance(own, (int, float)) and not isinstance(own, bool) and float(own) != float(taken):
        warnings.warn(
            f"the walk steps at {taken:g} s, the step its parameter set was found at, not the {float(own):g} s of "
            f"{Path(model) / 'simulation.toml'}; give dt (--dt) to choose the step", StepWarning, stacklevel=3)


def _walk_args(
    controller: object, params: object, duration: object, model: object, overrides: object, dt: object, terrain: object, scenario: object
) -> tuple[Any, ...]:
    """The checked arguments of a walk, in the order the core's simulate functions take them
    (model, controller, params, overrides, duration, then dt, terrain, scenario)."""
    controller = _controller_of(controller, params)
    duration = _positive_finite("duration", duration)
    if not DURATION_MIN <= duration <= DURATION_MAX:
        # the range a run's config.resolved.toml is read back with: every walk can be rerun
        raise ConfigError(f"<arguments>: duration: must be in [{DURATION_MIN:g}, {DURATION_MAX:g}] s, got {duration:g}")
    dt = None if dt is None else _positive_finite("dt", dt)
    if params is not None and not isinstance(params, (str, os.PathLike, Mapping)):
        raise ConfigError(f"<arguments>: params: must be a set name, a file path or a mapping of values, got {_short(params)}")
    if overrides is not None and not isinstance(overrides, Mapping):
        raise ConfigError(f"<arguments>: overrides: must be a mapping of parameter name to value, got {_short(overrides)}")
    for what, value in (("model", model), ("terrain", terrain), ("scenario", scenario)):
        if value is not None and not isinstance(value, (str, os.PathLike)):
            raise ConfigError(f"<arguments>: {what}: must be a path, got {_short(value)}")

    model_arg = _model_dir_arg(model)

    controller_arg = _controller_arg(controller, params, stacklevel=3)  # user -> simulate -> _walk_args -> here

    # params: default set, shipped set, file or mapping of values
    merged: dict[str, float] = {}
    params_arg: str | None = None
    if isinstance(params, Mapping):
        merged.update(_float_values("<params>", params, controller))
    elif params is not None:
        params_arg = _existing_file("params file", params) if _is_path(params) else str(params)
        if _is_path(params):
            _note_partial_set(params_arg, controller_arg)
    if overrides is not None:
        merged.update(_float_values("<overrides>", overrides, controller))

    scenario_arg = None if scenario is None else _scenario_arg(scenario)
    if terrain is not None:
        terrain = _existing_file("terrain file", terrain)
    return (model_arg, controller_arg, params_arg, merged or None, duration, dt, terrain, scenario_arg)


def simulate_to(
    out_dir: StrPath,
    controller: str | None = None,
    params: str | os.PathLike[str] | Mapping[str, float] | None = None,
    duration: float = 10.0,
    model: StrPath | None = None,
    *,
    overrides: Mapping[str, float] | None = None,
    dt: float | None = None,
    terrain: str | None = None,
    scenario: StrPath | None = None,
    force: bool = False,
) -> SimResult:
    """Simulate like :func:`simulate` with the recording on, streaming the trajectory into the
    run folder ``out_dir`` as the walk goes, so that memory stays flat however long it is (a
    600 s walk: see docs/reliability.md). The folder is written whole or not at all (an
    existing one is replaced only with ``force``). The result has the summary and configuration;
    its trajectory is None (read it back with :func:`reflexgait.analysis.load_run`).

    Raises:
        ConfigError, FileNotFoundError: As :func:`simulate`.
        FileExistsError: If ``out_dir`` holds files and ``force`` is false.
    """
    args = _walk_args(controller, params, duration, model, overrides, dt, terrain, scenario)
    with atomic_dir(out_dir, force=force, flag="out_dir", hint="give force=True to replace the folder whole, or choose another") as tmp:
        with TrajectoryWriter(tmp, TRAJECTORY_CSV, TRAJECTORY_NPZ) as w, _named_as_given(params, overrides):
            summary, config = _core.simulate_stream(*args[:5], w.append, *args[5:])
        _note_step(args, config)
        result = SimResult(summary, None, config)
        result._write(tmp)
    return result


def rerun(run: StrPath, *, record: bool = True) -> SimResult:
    """Re-make a run from its resolved configuration alone: ``run`` is a run folder (its
    ``config.resolved.toml``) or such a file. The configuration holds every value the run used
    (model, controller, parameters, initial state, scenario, step, duration), so the result is
    bitwise the run's, whatever has changed in the files it was made from.

    Raises:
        FileNotFoundError: If there is no such folder or file.
        ConfigError: If the configuration is damaged (the message names the key).
    """
    if not isinstance(run, (str, os.PathLike)):
        raise ConfigError(f"<arguments>: run: must be a run folder or a resolved configuration file, got {_short(run)}")
    flag_arg("record", record)
    path = Path(run)
    if path.is_dir():
        path = path / CONFIG_FILE
    if not path.is_file():
        raise FileNotFoundError(f"resolved configuration not found: {path}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a UTF-8 text file ({exc.reason})") from None
    summary, trajectory, config, build = _core.rerun(str(path), text, bool(record))
    if build is not None and build != BUILD:
        warnings.warn(f"{path} was written by build {build}, and this is {BUILD}: the walk is bitwise its record on the same build, "
                      "and may differ in its last digits on another", BuildWarning, stacklevel=2)
    if build != BUILD:
        config = _with_build(config)
    return SimResult(summary, trajectory if record else None, config)


def _with_build(text: str) -> str:
    """A run's record ``text`` naming this build in ``[run]``: a rerun's record is this build's
    walk (a record from before builds were recorded gains the line)."""
    lines = text.split("\n")
    head = next((i for i, line in enumerate(lines) if line.strip() == "[run]"), None)
    if head is None:
        return text
    end = next((i for i in range(head + 1, len(lines)) if lines[i].lstrip().startswith("[")), len(lines))
    at = next((i for i in range(head + 1, end) if re.match(r"\s*build\s*=", lines[i])), None)
    if at is None:
        lines.insert(head + 1, f"build = {json.dumps(BUILD)}")
    else:
        lines[at] = f"build = {json.dumps(BUILD)}"
    return "\n".join(lines)


def list_controllers() -> list[str]:
    """Names of the shipped controllers, the default first: ``["gh2010", "appendix_d"]``."""
    return list(_core.builtin_controllers())


def list_params(controller: str = "gh2010") -> list[str]:
    """Names of the parameter sets shipped for ``controller``.

    Args:
        controller: A shipped controller name.

    Raises:
        ConfigError: If the controller is unknown.
    """
    return list(_core.builtin_params(_known_controller(controller)))


def default_params(controller: str = "gh2010") -> str:
    """Name of the parameter set ``controller`` uses when none is given.

    Args:
        controller: A shipped controller name.

    Raises:
        ConfigError: If the controller is unknown.
    """
    return str(_core.default_params(_known_controller(controller)))


def free_params(controller: str | None = None, params: str | os.PathLike[str] | None = None) -> dict[str, tuple[float, float, float]]:
    """The free parameters of a walk's controller under a parameter set, as a study moves them:
    name -> (value, lower bound, upper bound), sorted by name. A value moved
    outside its bounds is refused by :func:`simulate` and :func:`simulate_batch`.

    Args:
        controller: As :func:`simulate` takes it (None: the controller a params file names, else
            ``gh2010``).
        params: A shipped set's name or a params file path; None for the controller's default set.

    Example: every value moved at random by 2 %, clipped to its bounds, 200 walks::

        free = reflexgait.free_params(params="opt-1.3-tolerant")
        rng = numpy.random.default_rng(11)
        rows = [{n: min(max(v * (1 + 0.02 * rng.standard_normal()), lo), hi) for n, (v, lo, hi) in free.items()}
                for _ in range(200)]
        table = reflexgait.simulate_batch(rows, params="opt-1.3-tolerant", duration=30.0)

    Raises:
        ConfigError: If the controller or set is unknown, or a file is malformed.
        FileNotFoundError: If a params or controller file does not exist.
    """
    if params is not None and not isinstance(params, (str, os.PathLike)):
        raise ConfigError(f"<arguments>: params: must be a set name or a params file path, got {_short(params)}")
    controller_arg = _controller_arg(_controller_of(controller, params), params, stacklevel=2)  # user -> free_params -> here
    params_arg = None if params is None else (_existing_file("params file", params) if _is_path(params) else str(params))
    return {p["name"]: (float(p["value"]), float(p["min"]), float(p["max"])) for p in _core.controller_params(controller_arg, params_arg) if p["free"]}


def _known_controller(controller: object, or_file: bool = False) -> str:
    name = _text_arg("controller", controller)
    known = _core.builtin_controllers()
    if name not in known:
        raise ConfigError(f"<arguments>: controller: unknown controller {_short(name)}; shipped controllers: {', '.join(known)}"
                          + (", or a controller TOML path" if or_file else ""))
    return name


def _controller_arg(controller: object, params: object, stacklevel: int) -> str:
    """A walk's controller, checked as every walk takes it (simulate, the robustness suite): a
    shipped name, or a controller file that exists, with the note of an edited copy of a shipped
    one that walks with its own values (no params, or only some given as values), warned at
    ``stacklevel`` as seen from here (the user's call)."""
    if not isinstance(controller, (str, os.PathLike)):
        raise ConfigError(f"<arguments>: controller: must be a controller name or file path, got {_short(controller)}")
    if not _is_path(controller):
        return _known_controller(str(controller), or_file=True)
    path = _existing_file("controller file", controller)
    if params is None or isinstance(params, Mapping):
        _note_own_values(path, stacklevel + 2)  # past _note_own_values and this function
    return path


# --- helpers


def _controller_of(controller: object, params: object) -> object:
    """``controller``, or for None the shipped controller that a params file names (its
    ``controller`` key), else ``gh2010``: a set exported for appendix_d runs as appendix_d
    without saying so twice. A set tuned on a controller file (its ``[provenance]`` names
    ``controller_file``) is refused: it needs that file, and an edited copy that kept a shipped
    name would otherwise walk, unannounced, under the shipped rules. A file that cannot be read
    is left for the loader to report; ``base`` is not followed."""
    if controller is not None:
        return controller
    if _is_path(params):
        try:
            # utf-8-sig: the core reads a file with a byte-order mark, so this does too
            data = tomllib.loads(Path(params).read_text(encoding="utf-8-sig"))  # type: ignore[arg-type]
        except (OSError, ValueError, UnicodeDecodeError):  # TOMLDecodeError is a ValueError
            data = {}
        named = data.get("controller")
        prov = data.get("provenance")
        if isinstance(prov, dict) and "controller_file" in prov:
            named_as = f" for controller {named!r}" if isinstance(named, str) else ""
            raise ConfigError(f"{params}: provenance: controller_file: this set{named_as} was tuned on the controller file "
                              f"{prov['controller_file']!r}; give that file as its controller (--controller FILE, or controller= in Python)")
        if isinstance(named, str) and named in _core.builtin_controllers():
            return named
    return "gh2010"


def _is_path(value: object) -> bool:
    """Whether a controller/params argument names a file rather than a shipped name."""
    if isinstance(value, os.PathLike):
        return True
    if isinstance(value, str):
        if "/" in value or os.sep in value or value.lower().endswith(".toml"):
            return True
        # a bare name is a shipped one first, as the core reads it, else a file that is there
        # (`EXPPARAMS`): the two must agree, or the file's controller key goes unread
        return os.path.isfile(value) and not _shipped_name(value)
    return False


def _shipped_name(value: str) -> bool:
    """Whether ``value`` is a shipped controller's name or a set shipped for one."""
    return value in _core.builtin_controllers() or any(value in _core.builtin_params(c) for c in _core.builtin_controllers())


def _existing_file(what: str, value: object, where: str | None = None) -> str:
    """``value`` as the path of a file that is there; a refusal starts with ``where``
    (``<arguments>: rows[2]``) where given."""
    path = Path(os.fspath(value))  # type: ignore[arg-type]
    if not path.exists():
        raise FileNotFoundError(f"{where + ': ' if where else ''}{what} not found: {path}")
    if path.is_dir():
        raise ConfigError(f"{where or '<arguments>'}: {what}: must be a file, got the directory {path}")
    return str(path)


def _scenario_arg(value: object, where: str | None = None) -> str:
    """A scenario file that is there, or the name of a shipped scenario (``combined``; see
    :func:`list_scenarios`) where no file of that name is."""
    if isinstance(value, str) and not Path(value).exists() and value in _core.builtin_scenarios():
        return value
    try:
        return _existing_file("scenario file", value, where)
    except FileNotFoundError as e:
        raise FileNotFoundError(f"{e} (nor a shipped scenario: {', '.join(_core.builtin_scenarios())})") from None


def list_scenarios() -> list[str]:
    """Names of the shipped example scenarios, which ``scenario=`` (``--scenario``) takes where no
    file of that name is there: ``["step_up_5cm", ...]`` (docs/scenarios.md)."""
    return list(_core.builtin_scenarios())


#: the range of a walk's duration [s], as `reflexgait rerun` reads it back (it is rounded to a
#: whole number of steps)
DURATION_MIN, DURATION_MAX = 1e-6, 1e5


def _model_dir_arg(model: object) -> str | None:
    """A model directory argument, checked: None for the built-in model."""
    if model is None:
        return None
    if not isinstance(model, (str, os.PathLike)):
        raise ConfigError(f"<arguments>: model: must be a path, got {_short(model)}")
    if os.fspath(model) == "":
        # Path("") is the working directory, which would be read as a model folder
        raise ConfigError("<arguments>: model: must be a model folder (holding segments.toml, ...) or None for the built-in model, got ''")
    path = Path(model)
    if not path.exists():
        raise FileNotFoundError(f"model directory not found: {path}")
    if not path.is_dir():
        raise ConfigError(f"<arguments>: model: must be a directory, got the file {_short(str(path))}")
    return str(path)


#: the most worker threads a batch takes (an experiment file's `backend.threads` has the same bound)
THREADS_MAX = 1024


def _threads_arg(value: object) -> int | None:
    """A ``threads`` argument, checked: None (all cores) or an integer in [1, THREADS_MAX]."""
    if value is None:
        return None
    if not (is_real(value) and isinstance(value, (int, np.integer)) and 1 <= value <= THREADS_MAX):
        raise ConfigError(f"<arguments>: threads: must be an integer in [1, {THREADS_MAX}] or None (all cores), got {_short(value)}")
    return int(value)


def _positive_finite(name: str, value: object) -> float:
    if not is_real(value):
        raise ConfigError(f"<arguments>: {name}: must be a finite number > 0 [s], got {_short(value)}")
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x) or x <= 0.0:
        raise ConfigError(f"<arguments>: {name}: must be a finite number > 0 [s], got {_short(value)}")
    return x


def _text_arg(name: str, value: object) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"<arguments>: {name}: must be a string, got {_short(value)}")
    return value


def _float_values(where: str, values: Mapping[str, Any], controller: object = None) -> dict[str, float]:
    """``values`` as floats; an error starts with ``where`` (``<overrides>``)."""
    out: dict[str, float] = {}
    for key, value in values.items():
        if not isinstance(key, str) or not key:
            raise ConfigError(f"{where}: parameter names must be non-empty strings, got {_short(key)}")
        x = math.nan
        if is_real(value):
            try:
                x = float(value)
            except OverflowError:
                x = math.inf
        if not math.isfinite(x):
            name = key if key.isidentifier() else _short(key, 60)
            raise ConfigError(f"{where}: {name}: must be a finite number{_bounds_of(controller, key)}, got {_short(value)}")
        out[key] = x
    return out


def _bounds_of(controller: object, name: str) -> str:
    """`` in [lo, hi]`` for a controller parameter, as the core words a value out of range; else ''."""
    if not isinstance(controller, (str, os.PathLike)):
        return ""
    try:
        decl = {d["name"]: d for d in _core.controller_params(os.fspath(controller), None)}
    except (ConfigError, OSError):
        return ""  # the controller's own error comes when it is loaded
    d = decl.get(name)
    # a fixed value's bounds are infinite: it need only be finite
    return f" in [{d['min']:g}, {d['max']:g}]" if d is not None and math.isfinite(d["min"]) and math.isfinite(d["max"]) else ""


# after the helpers it uses are defined
from reflexgait.batch import BatchResult, simulate_batch  # noqa: E402
