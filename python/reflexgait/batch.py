"""Many simulations in one call: parameter sweeps, sets against scenarios, whole studies.

:func:`simulate_batch` runs its rows in parallel in the core (rayon, GIL released) and returns a
:class:`BatchResult`, a table of summaries as a dict of numpy arrays. Each row is a mapping:
``controller``, ``params`` (a set name or params file), ``scenario`` (a scenario file, or a
shipped scenario's name where no such file is) and ``dt`` override the call's defaults, and
every other key is a parameter value (a controller parameter, an ``init.*`` value or a model file's
number, ``model.muscles.ta.f_max``) applied
on top. A row's result is bitwise the one ``simulate()`` gives for it, whatever the batch, its
order or the thread count.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from reflexgait import (ConfigError, _controller_arg, _controller_of, _core, _existing_file, _scenario_arg, _float_values, _is_path, _model_dir_arg,
                        _named_as_given, _note_partial_set, _positive_finite, _threads_arg, _walk_args)
from reflexgait.io import flag_arg, short_repr

__all__ = ["simulate_batch", "BatchResult", "ROW_KEYS"]

#: Row keys that are not parameter values.
ROW_KEYS = ("controller", "params", "scenario", "dt")


class BatchResult(Mapping[str, np.ndarray]):
    """Summaries of a batch, one array per summary field (``walked`` bool, ``fall_reason``
    object, counts int64, the rest float64 with NaN where the summary has None), one entry per
    row in input order. :attr:`summaries` keeps the dicts as ``simulate()`` gives them."""

    def __init__(self, summaries: list[dict[str, Any]]) -> None:
        self.summaries = summaries
        # an empty batch has the same columns, each empty and of its kind, so that code written
        # for a table of results runs on none
        first = summaries[0] if summaries else _core.summary_template()
        cols: dict[str, np.ndarray] = {}
        for k in first:
            vals = [s[k] for s in summaries]
            if k == "walked":
                cols[k] = np.array(vals, dtype=bool)
            elif k == "fall_reason":
                cols[k] = np.array(vals, dtype=object)
            elif all(isinstance(v, int) and not isinstance(v, bool) for v in vals or [first[k]]):
                cols[k] = np.array(vals, dtype=np.int64)
            else:
                cols[k] = np.array([math.nan if v is None else float(v) for v in vals], dtype=np.float64)
        self._cols = cols

    def __getitem__(self, key: str) -> np.ndarray:
        try:
            return self._cols[key]
        except KeyError:
            raise KeyError(f"{key!r}: no such column; the columns are {', '.join(self._cols)}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._cols)

    def __len__(self) -> int:
        return len(self._cols)

    @property
    def n_rows(self) -> int:
        """Number of rows (simulations)."""
        return len(self.summaries)

    def to_pandas(self) -> Any:
        """The table as a pandas DataFrame (pandas is optional)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("BatchResult.to_pandas needs pandas (pip install pandas); the result is also a dict of numpy arrays") from None
        return pd.DataFrame(dict(self._cols))

    def __repr__(self) -> str:
        return f"BatchResult({self.n_rows} rows, {len(self)} fields)"


def _row(i: int, row: object, controller: object, params: object, scenario: object, dt: object) -> tuple[str, str | None, list[tuple[str, float]], str | None, float | None]:
    if not isinstance(row, Mapping):
        raise ConfigError(f"<arguments>: rows[{i}]: must be a mapping of parameter values (and controller, params, scenario, dt), got {short_repr(row)}")
    where = f"<arguments>: rows[{i}]"
    p = row.get("params", params)
    # as simulate: without a controller, the shipped one the row's params file names
    try:
        c = _controller_of(row.get("controller", controller), p)
    except ConfigError as e:
        raise ConfigError(f"{where}: {e}") from None
    s = row.get("scenario", scenario)
    d = row.get("dt", dt)
    for key in ("model", "terrain"):
        if key in row:
            raise ConfigError(f"{where}: {key}: not a key of a row (a row holds {', '.join(ROW_KEYS)} and parameter values); "
                              + ("give model= for every row" if key == "model" else "a row's ground comes from its scenario file, or from the model folder's terrain"))
    if not isinstance(c, (str, os.PathLike)):
        raise ConfigError(f"{where}: controller: must be a controller name or file path, got {short_repr(c)}")
    # a file checked, with the note simulate gives for it (said once: the warning filter keeps one
    # of the same words; user -> simulate_batch -> _row -> here); a shipped name is the core's to
    # check, which names the row or the option
    c_arg = _controller_arg(c, p, stacklevel=3) if _is_path(c) else str(c)
    base: dict[str, float] = {}
    if isinstance(p, Mapping):
        base = _float_values(f"{where}: params", p, c_arg)
        p_arg = None
    elif p is None:
        p_arg = None
    elif isinstance(p, (str, os.PathLike)):
        p_arg = _existing_file("params file", p, where) if _is_path(p) else str(p)
        if _is_path(p):
            _note_partial_set(p_arg, c_arg)
    else:
        raise ConfigError(f"{where}: params: must be a set name, a file path or a mapping, got {short_repr(p)}")
    if s is not None and not isinstance(s, (str, os.PathLike)):
        raise ConfigError(f"{where}: scenario: must be a path, got {short_repr(s)}")
    s_arg = None if s is None else _scenario_arg(s, where)
    d_arg = None if d is None else _positive_finite(f"rows[{i}]: dt", d)
    values = {**base, **_float_values(where, {k: v for k, v in row.items() if k not in ROW_KEYS}, c_arg)}
    return c_arg, p_arg, list(values.items()), s_arg, d_arg


def _check_shared(controller: object, params: object, scenario: object, dt: object, model: object) -> None:
    """The call's own controller, params, scenario and dt, checked once as :func:`simulate`
    checks them (with a 1 ms walk), so that a refusal names the argument and not the first row
    that takes it."""
    if all(v is None for v in (controller, params, scenario, dt)):
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the notes are the rows' to give, once
        a = _walk_args(controller, params, 1e-3, model, None, dt, None, scenario)
        with _named_as_given(params, None):
            _core.simulate(*a[:5], False, *a[5:])


def simulate_batch(
    rows: Sequence[Mapping[str, Any]],
    *,
    controller: str | None = None,
    params: str | os.PathLike[str] | Mapping[str, float] | None = None,
    duration: float = 10.0,
    scenario: str | os.PathLike[str] | None = None,
    dt: float | None = None,
    model: str | os.PathLike[str] | None = None,
    threads: int | None = None,
    progress: bool = False,
) -> BatchResult:
    """Simulate every row for ``duration`` seconds, in parallel, and tabulate the summaries.

    Example::

        import numpy as np, reflexgait
        rows = [{"G_SOL": g} for g in np.linspace(0.6, 1.8, 13)]
        table = reflexgait.simulate_batch(rows, duration=20.0)
        table["mean_speed"], table["walked"]

    Args:
        rows: One mapping per simulation (see the module docstring).
        controller, params, scenario, dt: Defaults for rows that do not give their own. A row
            without a controller takes, as :func:`reflexgait.simulate` does, the shipped
            controller its params file names, else gh2010.
        duration: Simulated time of each row [s].
        model: Model directory for every row (None: the built-in model).
        threads: Worker threads, 1 to 1024 (None: all cores). Results do not depend on it.
        progress: Show a progress bar (tqdm) on stderr; the batch then runs in chunks.

    Raises:
        ConfigError: If a row is malformed or names an unknown parameter, set or value out of
            range; the message names the row as ``rows[i]``. The call's own controller, params,
            scenario and dt are checked first, as :func:`reflexgait.simulate` checks them. No row
            runs until every row is valid.
        FileNotFoundError: If a named file does not exist (a row's named by its row).
    """
    if isinstance(rows, (str, bytes, Mapping)) or not isinstance(rows, Sequence):
        raise ConfigError(f"<arguments>: rows: must be a sequence of mappings, got {short_repr(rows)}")
    duration = _positive_finite("duration", duration)
    threads = _threads_arg(threads)
    progress = flag_arg("progress", progress)
    model_arg = _model_dir_arg(model)
    _check_shared(controller, params, scenario, dt, model)
    # a loop, not a comprehension: a row's notes point at the caller's line, and a comprehension
    # is a frame of its own before Python 3.12
    spec = []
    for i, r in enumerate(rows):
        spec.append(_row(i, r, controller, params, scenario, dt))
    if not spec:
        return BatchResult([])
    if not progress:
        return BatchResult(list(_core.simulate_batch(model_arg, spec, duration, True, threads)))
    from tqdm import tqdm

    # the whole batch is checked first, so that a bad last row fails before the first chunk runs
    _core.simulate_batch(model_arg, spec, duration, True, threads, check_only=True)
    chunk = max(4 * (threads or os.cpu_count() or 1), 8)
    out: list[dict[str, Any]] = []
    with tqdm(total=len(spec), unit="walk", desc="batch", dynamic_ncols=True) as bar:
        for k in range(0, len(spec), chunk):
            part = spec[k : k + chunk]
            out.extend(_core.simulate_batch(model_arg, part, duration, True, threads))
            bar.update(len(part))
    return BatchResult(out)
