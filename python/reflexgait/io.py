"""Atomic file output.

Every file reflexgait writes goes through these helpers: the content is written to a
temporary file in the destination directory, flushed and fsynced, then moved over the
destination with :func:`os.replace`. A reader therefore sees either the old file or the
complete new one, never a partial write, even if the process is killed mid-way.
"""

from __future__ import annotations

import contextlib
import errno
import glob
import math
import os
import re
import secrets
import shutil
import tempfile
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from reflexgait._core import ConfigError

__all__ = ["TrajectoryWriter", "atomic_open", "atomic_write_text", "atomic_write_bytes", "atomic_savez", "atomic_dir", "check_replaceable", "json_safe", "short_repr"]

StrPath = str | os.PathLike[str]


@contextlib.contextmanager
def atomic_open(path: StrPath, mode: str = "w", *, encoding: str = "utf-8") -> Iterator[IO[Any]]:
    """Open a temporary file that replaces ``path`` when the block exits without error.

    The temporary file lives in the same directory as ``path`` (so the final rename is
    atomic) and is created with the usual ``0o666 & ~umask`` permissions. On error it is
    removed and ``path`` is left untouched.

    Args:
        path: Destination file. Its directory must exist.
        mode: ``"w"`` for text (UTF-8, ``\\n`` line endings) or ``"wb"`` for bytes.
        encoding: Text encoding; ignored in binary mode.

    Yields:
        The open file object.

    Raises:
        ValueError: If ``mode`` is neither ``"w"`` nor ``"wb"``.
        OSError: If the temporary file cannot be created or the rename fails.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open: mode must be 'w' or 'wb', got {mode!r}")
    path = Path(path)
    remove_stale(path)  # what a writer of this file killed before its rename left
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(tmp, flags, 0o666)
    except OSError as e:
        # name the file asked for, not the hidden temporary beside it
        raise OSError(e.errno, f"cannot write there ({e.strerror})", str(path)) from None
    try:
        if mode == "w":
            f: IO[Any] = os.fdopen(fd, "w", encoding=encoding, newline="\n")
        else:
            f = os.fdopen(fd, "wb")
    except BaseException:
        os.close(fd)
        tmp.unlink(missing_ok=True)
        raise
    try:
        with f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        try:
            os.replace(tmp, path)
        except OSError as e:  # e.g. a folder of that name: named as asked for, as above
            raise OSError(e.errno, f"cannot write there ({e.strerror})", str(path)) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


class TrajectoryWriter:
    """Writes ``trajectory.csv`` and ``trajectory.npz`` into a folder from chunks of samples,
    holding one chunk at a time, so that a long recording streams to disk with flat memory.

    The CSV gets a header row of channel names, then one row per sample (``%.9g``). Each
    channel also goes to a raw file, and :meth:`close` packs them into the npz one by one (as
    ``np.savez_compressed`` would name them, deflated at level 1; numpy itself writes an npz only from
    arrays held whole in memory, hence zipfile and ``np.lib.format`` here). Both files appear only when
    :meth:`close` succeeds; :meth:`abort` (or an error in a ``with`` block) leaves neither.
    """

    def __init__(self, out_dir: StrPath, csv_name: str, npz_name: str) -> None:
        self.out = Path(out_dir)
        self.csv_name, self.npz_name = csv_name, npz_name
        self.names: list[str] | None = None
        self.samples = 0
        # everything is written in a hidden folder beside the files and moved into place at the end
        self._raw_dir = Path(tempfile.mkdtemp(prefix=".raw.", dir=self.out))
        self._csv: IO[str] = open(self._raw_dir / "table.csv", "w", encoding="utf-8", newline="\n")  # noqa: SIM115
        self._raw: dict[str, IO[bytes]] = {}

    def append(self, chunk: Mapping[str, np.ndarray]) -> None:
        """Add the samples of ``chunk`` (channel -> 1-D array, the same channels every time)."""
        if self.names is None:
            self.names = [str(k) for k in chunk]
            self._csv.write(",".join(self.names) + "\n")
            for i, n in enumerate(self.names):
                self._raw[n] = open(self._raw_dir / f"{i}.f8", "wb")  # noqa: SIM115 (closed in close/abort)
        elif list(chunk) != self.names:
            raise ValueError("TrajectoryWriter: a chunk must have the channels of the first one")
        cols = [np.ascontiguousarray(chunk[n], dtype="<f8").reshape(-1) for n in self.names]
        if not cols or len(cols[0]) == 0:
            return
        np.savetxt(self._csv, np.column_stack(cols), fmt="%.9g", delimiter=",")
        for n, c in zip(self.names, cols):
            c.tofile(self._raw[n])
        self.samples += len(cols[0])

    def close(self) -> None:
        """Finish both files."""
        try:
            for f in self._raw.values():
                f.close()
            self._csv.flush()
            os.fsync(self._csv.fileno())
            self._csv.close()
            # recorded doubles deflate by 9 % at level 1 and at zlib's default 6 alike, and level 1
            # is 1.7x faster (1.7 s against 2.9 s for a 120 s walk)
            with atomic_open(self.out / self.npz_name, "wb") as f, zipfile.ZipFile(f, "w", zipfile.ZIP_DEFLATED, compresslevel=1, allowZip64=True) as z:
                for i, n in enumerate(self.names or []):
                    with z.open(f"{n}.npy", "w", force_zip64=True) as member, open(self._raw_dir / f"{i}.f8", "rb") as raw:
                        np.lib.format.write_array_header_1_0(member, {"descr": "<f8", "fortran_order": False, "shape": (self.samples,)})
                        shutil.copyfileobj(raw, member, 1 << 20)
            os.replace(self._raw_dir / "table.csv", self.out / self.csv_name)
            _fsync_dir(self.out)
        except BaseException:
            self.abort()
            raise
        shutil.rmtree(self._raw_dir, ignore_errors=True)

    def abort(self) -> None:
        """Leave neither file."""
        for f in [*self._raw.values(), self._csv]:
            f.close()
        shutil.rmtree(self._raw_dir, ignore_errors=True)

    def __enter__(self) -> TrajectoryWriter:
        return self

    def __exit__(self, exc_type: object, *rest: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def atomic_write_text(path: StrPath, text: str, *, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_open`).

    Args:
        path: Destination file. Its directory must exist.
        text: Content; ``\\n`` is written as is on every platform.
        encoding: Text encoding.
    """
    with atomic_open(path, "w", encoding=encoding) as f:
        f.write(text)


def atomic_write_bytes(path: StrPath, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_open`).

    Args:
        path: Destination file. Its directory must exist.
        data: Content.
    """
    with atomic_open(path, "wb") as f:
        f.write(data)


def atomic_savez(path: StrPath, arrays: Mapping[str, np.ndarray], *, compressed: bool = True) -> None:
    """Save ``arrays`` as an ``.npz`` archive at ``path`` atomically.

    The archive holds one member per key, in the mapping's order. Unlike
    :func:`numpy.savez`, no ``.npz`` suffix is appended to ``path``.

    Args:
        path: Destination file. Its directory must exist.
        arrays: Name -> array.
        compressed: Use :func:`numpy.savez_compressed` (default) rather than :func:`numpy.savez`.
    """
    save = np.savez_compressed if compressed else np.savez
    with atomic_open(path, "wb") as f:
        save(f, **dict(arrays))


#: Files that only a reflexgait command writes (a run, an optimization, the robustness suite, an
#: exported viewer): ``force`` replaces a folder that holds one of them, never another folder.
OUTPUT_MARKERS = ("summary.json", "config.resolved.toml", "checkpoint.pkl", "history.csv", "robustness.csv", "viewer.json")


def other_separator(header: list[str]) -> str | None:
    """What separates a CSV header read as one column, where that is not a comma: "semicolons" or
    "tabs" (a spreadsheet's other exports), else None."""
    if len(header) == 1:
        for sep, name in ((";", "semicolons"), ("\t", "tabs")):
            if sep in header[0]:
                return name
    return None


def flag_arg(name: str, value: object) -> bool:
    """A True/False argument of the API, checked: a string such as "no" is truthy, and for
    ``force`` that would replace a run the user meant to keep."""
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(f"<arguments>: {name}: must be True or False, got {short_repr(value)}")
    return bool(value)


def check_replaceable(path: StrPath, *, force: bool = False, flag: str = "--out", hint: str = "") -> None:
    """Refuse a run folder :func:`atomic_dir` would not replace, or could not write (callers
    check before long work).

    ``flag`` is the option that named the folder, ``hint`` what the message suggests instead of
    the default "give --force to replace the folder whole, or choose another".

    Raises:
        FileExistsError: If ``path`` holds files and ``force`` is false, or holds files of
            which none is a reflexgait output (:data:`OUTPUT_MARKERS`).
        NotADirectoryError: If ``path`` exists and is not a folder.
        PermissionError: If the system will not let a folder be made there.
    """
    force = flag_arg("force", force)
    if not isinstance(path, (str, os.PathLike)):
        raise ConfigError(f"<arguments>: {flag}: must be a folder path, got {short_repr(path)}")
    dest = Path(path)
    refuse_working_directory(dest, flag)
    if dest.exists() and not dest.is_dir():
        raise NotADirectoryError(f"{flag} {dest} is not a directory")
    if dest.is_dir() and any(dest.iterdir()):
        if not force:
            raise FileExistsError(f"{flag} {dest} already holds files; {hint or 'give --force to replace the folder whole, or choose another'}")
        if not any((dest / f).exists() for f in OUTPUT_MARKERS):
            raise FileExistsError(f"{flag} {dest} holds files that no reflexgait command wrote (none of {', '.join(OUTPUT_MARKERS)}); "
                                  "force replaces only an output folder: choose another")
    check_writable(dest, flag)


def check_own_file(path: StrPath, kind: str, head: str, flag: str = "--out", instead: str | None = None, *, within: int = 0) -> None:
    """Refuse to replace a file that is not an earlier output of the same ``kind`` (``analysis``,
    ``report``), told by the ``head`` its writer begins every such file with: a mistyped
    ``--out`` must not overwrite a run's trajectory or a script. ``flag`` is the option that named
    the file ("" for a default place); ``instead`` the way out the message suggests, for a writer
    whose option names a folder of fixed file names rather than the file. With ``within``, the
    mark may stand anywhere in the file's first ``within`` bytes (a video's comment, which its
    container puts after a header of its own).

    Raises:
        FileExistsError: If ``path`` is a file that does not begin with ``head``.
    """
    dest = Path(path)
    if not dest.is_file():
        return
    want = head.encode()
    with open(dest, "rb") as f:
        if (want in f.read(within)) if within else f.read(len(want)) == want:
            return
    if instead is None:
        instead = "choose another name" if flag else "give another place (--out FILE)"
    raise FileExistsError(f"{flag + ' ' if flag else ''}{dest}: the file is there and is not an earlier {kind} a reflexgait command wrote; "
                          f"{instead}, or remove it first")


def check_writable(dest: Path, flag: str = "--out", *, inside: bool = False) -> None:
    """Refuse, before the work, a place the system will not let ``dest`` be written: a hidden
    folder is made and removed in the nearest folder on the way to it (permission bits do not
    tell: an immutable folder or a read-only file system refuses root too); with ``inside``, in
    ``dest`` itself where it is a folder (a writer that writes into it rather than replacing it).
    ``flag`` is the option that named it ("" for a default place)."""
    where = f"{flag} {dest}" if flag else str(dest)
    blocker = file_in_the_way(dest)
    if blocker is not None:
        raise NotADirectoryError(errno.ENOTDIR, f"{blocker} is a file, not a folder", where)
    base = dest if inside and dest.is_dir() else next((a for a in dest.parents if a.is_dir()), Path("."))
    try:
        probe = tempfile.mkdtemp(prefix=f".{dest.name}.probe.", dir=base)
    except OSError as e:
        # a refusal to write is the user's path; another fault (a full disk) is the system's.
        # OSError(errno, ...) is already a PermissionError for EACCES and EPERM; EROFS is not
        kind = PermissionError if e.errno in (errno.EACCES, errno.EPERM, errno.EROFS) else OSError
        raise kind(e.errno, f"cannot write there ({e.strerror})", where) from None
    os.rmdir(probe)


def refuse_working_directory(dest: Path, flag: str = "--out") -> None:
    """Refuse a folder to be replaced whole that is the working directory or holds it: it would
    take everything in it (``--out . --force``)."""
    try:
        here = Path.cwd().resolve()
    except FileNotFoundError:
        return  # the working directory is gone: there is nothing of it to take
    there = Path(os.path.abspath(dest)).resolve()
    if there == here or there in here.parents:
        raise FileExistsError(f"{flag} {dest} is the working directory{' or above it' if there != here else ''}; give a folder of its own")


def stale_siblings(dest: Path) -> list[tuple[Path, str]]:
    """The hidden temporaries (``.NAME.PID.HEX.tmp``) and set-aside copies (``.NAME.PID.HEX.old``,
    :func:`move_aside`) beside ``dest`` that a process killed with SIGKILL left, as (path, "tmp" or
    "old"): their names carry the process id, and only those of processes no longer running on
    this machine are listed (a run still writing beside it keeps its own). POSIX only: elsewhere
    ``os.kill(pid, 0)`` is no harmless probe, and none are listed."""
    if os.name != "posix":
        return []
    try:
        siblings = sorted(dest.parent.glob(f".{glob.escape(dest.name)}.*.*"))
    except OSError:
        return []
    out = []
    for p in siblings:
        # a temporary may end in its destination's suffix too (an MP4's, for ffmpeg)
        m = re.fullmatch(r"([0-9]+)\.[0-9a-f]{8}\.(tmp|old)(\.[A-Za-z0-9]{1,8})?", p.name[len(dest.name) + 2 :])
        if m is None:
            continue  # not a name this module makes: a user's file, or another folder's
        try:
            os.kill(int(m.group(1)), 0)
            continue  # the process lives
        except ProcessLookupError:
            pass
        except (PermissionError, OverflowError, OSError):
            continue  # another user's, or not a process id: not ours to touch
        out.append((p, m.group(2)))
    return out


def remove_stale(dest: Path) -> None:
    """Remove what :func:`stale_siblings` lists beside ``dest``, but for the only copy of a
    folder that a writer moved aside and died before replacing."""
    for p, kind in stale_siblings(dest):
        if kind == "old" and not dest.exists():
            continue  # the only copy of the folder, moved aside by a writer that died: keep it
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                p.unlink()


def move_aside(path: StrPath) -> Path:
    """Rename ``path`` to a hidden sibling and return it: out of the way in one step, removed or
    put back by the caller once what replaces it is known to have succeeded."""
    dest = Path(path)
    old = dest.with_name(f".{dest.name}.{os.getpid()}.{secrets.token_hex(4)}.old")
    os.replace(dest, old)
    return old


def file_in_the_way(path: str | os.PathLike[str]) -> Path | None:
    """The nearest of ``path``'s parent folders that is a file (so ``path`` cannot be made), or None."""
    return next((a for a in Path(path).parents if a.exists() and not a.is_dir()), None)


def make_dir(path: str | os.PathLike[str]) -> Path:
    """``path`` made as a folder, with its parents (``mkdir -p``); a file where a folder must be is
    named, where ``mkdir`` says only "File exists"."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        if p.exists() and not p.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, "a file is there, not a folder", str(p)) from None
        blocker = file_in_the_way(p)
        if blocker is None:  # not a file: a dangling link, say, which mkdir words well enough
            raise
        raise NotADirectoryError(errno.ENOTDIR, f"{blocker} is a file, not a folder", str(p)) from None
    return p


@contextlib.contextmanager
def atomic_dir(path: StrPath, *, force: bool = False, flag: str = "--out", hint: str = "") -> Iterator[Path]:
    """A temporary sibling folder that becomes ``path`` when the block exits without error.

    A run folder holds several files that belong together (summary, trajectory, later the
    report and animation made from them), so a run replaces the folder whole: an older run's
    files never stay beside a newer run's. An existing non-empty ``path`` is refused unless
    ``force``; on error or interrupt the temporary folder is removed and ``path`` is untouched.

    Raises:
        FileExistsError: If ``path`` holds files and ``force`` is false.
        NotADirectoryError: If ``path`` exists and is not a folder.
    """
    check_replaceable(path, force=force, flag=flag, hint=hint)
    dest = Path(path)
    remove_stale(dest)
    tag = f"{os.getpid()}.{secrets.token_hex(4)}"
    tmp = dest.with_name(f".{dest.name}.{tag}.tmp")
    try:
        make_dir(dest.parent)
        tmp.mkdir()
    except NotADirectoryError:
        raise
    except OSError as e:
        # name the folder asked for, not the hidden temporary beside it
        raise OSError(e.errno, f"cannot create the folder ({e.strerror})", str(dest)) from None
    try:
        yield tmp
        _fsync_dir(tmp)
        if dest.exists():
            old = move_aside(dest)
            try:
                os.replace(tmp, dest)
            except BaseException:
                os.replace(old, dest)  # the folder that was there comes back
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, dest)
        _fsync_dir(dest.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def is_real(value: object) -> bool:
    """Whether ``value`` is a real number: an int, float or numpy scalar, not a bool (a string
    "1" is not: a type error said in the option's own words beats one from deep inside numpy)."""
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))


def short_repr(value: object, limit: int = 80) -> str:
    """``repr(value)`` cut to ``limit`` characters: error messages must stay one readable line."""
    r = repr(value)
    return r if len(r) <= limit else r[:limit] + f"... ({len(r) - limit} more characters)"


def json_safe(value: Any) -> Any:
    """Convert ``value`` into something :func:`json.dumps` accepts with ``allow_nan=False``.

    Mappings, lists and tuples are converted recursively, numpy arrays and scalars become
    Python lists and numbers, and non-finite floats become None (JSON ``null``).
    """
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _fsync_dir(directory: Path) -> None:
    """Flush a directory entry to disk so a completed rename survives a crash (POSIX only)."""
    if os.name != "posix":
        return
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
