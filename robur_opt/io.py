"""Output files that never lose data.

* Every file is written to a temporary name in its target folder, flushed, then renamed into place
  (:func:`write_json`, :func:`write_npz`, :func:`write_csv`, :func:`save_figure`): a crash leaves the old
  file or the new one, never half of one.  Files get the permissions the umask allows (``mkstemp`` alone
  would make them 0600).
* A set of files that belong together (a solve's JSON, NPZ files and figure; an export's CSV and JSON) is
  written through a :class:`FileSet`: every member is staged first, and only when all are staged are they
  renamed into place; should a rename fail, the members already replaced are restored.  So the set is
  replaced as a unit or not at all.
* :func:`output_folder` checks an ``--out`` folder before any work (creatable, writable, not a file).
* :class:`RunFolderLock` holds a run folder against a second writer (``fcntl.flock``, released by the
  kernel when the process dies, so a killed run never leaves a stale lock).
"""

from __future__ import annotations

import csv
import fcntl
import hashlib
import json
import math
import os
import tempfile
import zipfile
import zlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from robur_opt.errors import FolderInUseError, UserInputError


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _stage(path: Path, write: Callable[[IO[Any]], None], binary: bool) -> str:
    """Write a temporary file beside ``path`` (mode from the umask); returns its name."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(handle, 0o666 & ~_umask())
        with os.fdopen(handle, "wb" if binary else "w", **({} if binary else {"newline": "", "encoding": "utf-8"})) as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
    except BaseException as error:
        if os.path.exists(temporary):
            os.unlink(temporary)
        if isinstance(error, OSError) and not error.filename:   # a full disk: say which file could not be written
            raise OSError(error.errno, error.strerror or str(error), str(path)) from error
        raise
    return temporary


def _atomic_write(path: str | Path, write: Callable[[IO[Any]], None], binary: bool) -> Path:
    """One file, written as a set of one (:class:`FileSet`)."""
    with FileSet() as files:
        return files._add(path, write, binary)


def to_jsonable(value: Any) -> Any:
    """Convert numpy scalars/arrays and non-finite floats into JSON-safe values (NaN/inf become None)."""
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    return value


def json_digest(value: Any) -> str:
    """SHA-256 of ``value`` as canonical JSON (sorted keys, values as :func:`to_jsonable` writes them), so that
    what is written and what is read back have the same digest: how a tool tells its own file from an
    edited or damaged one."""
    text = json.dumps(to_jsonable(value), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def first_difference(expected: Any, found: Any, where: str = "") -> str | None:
    """The first field (dotted path) where two JSON-like values differ, with both values; None if equal."""
    if isinstance(expected, Mapping) and isinstance(found, Mapping):
        for key in list(expected) + [k for k in found if k not in expected]:
            path = f"{where}.{key}" if where else str(key)
            if key not in found:
                return f"{path} is missing (expected {expected[key]!r})"
            if key not in expected:
                return f"{path}={found[key]!r} is not expected"
            difference = first_difference(expected[key], found[key], path)
            if difference:
                return difference
        return None
    if isinstance(expected, list) and isinstance(found, list) and len(expected) == len(found):
        for k, (a, b) in enumerate(zip(expected, found)):
            difference = first_difference(a, b, f"{where}[{k}]")
            if difference:
                return difference
        return None
    return None if expected == found else f"{where or 'value'}: {found!r} here, {expected!r} asked for"


def read_json(path: str | Path, what: str) -> Any:
    """A JSON file the tool wrote, with a missing, unreadable or malformed file reported as one line."""
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UserInputError(f"{what} {path}: no such file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise UserInputError(f"{what} {path}: not valid JSON ({error})") from None
    except OSError as error:
        raise UserInputError(f"{what} {path}: cannot be read ({error.strerror})") from None


def read_npz(path: str | Path, what: str, required: Sequence[str] = ()) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` file the tool wrote; a missing, truncated or incomplete file (lacking one
    of ``required``) is reported as one line.  Object arrays are never loaded (no pickles)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except FileNotFoundError:
        raise UserInputError(f"{what} {path}: no such file") from None
    except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as error:
        raise UserInputError(f"{what} {path}: not a readable .npz archive ({type(error).__name__}: {error})") from None
    missing = [name for name in required if name not in arrays]
    if missing:
        raise UserInputError(f"{what} {path}: lacks the array(s) {', '.join(missing)}")
    return arrays


def _json_writer(data: Mapping[str, Any]) -> Callable[[IO[Any]], None]:
    text = json.dumps(to_jsonable(data), indent=2, sort_keys=False) + "\n"
    return lambda f: f.write(text)


def _npz_writer(arrays: Mapping[str, Any]) -> Callable[[IO[Any]], None]:
    return lambda f: np.savez(f, **{k: np.asarray(v) for k, v in arrays.items()})


def _figure_writer(path: Path, figure: Any, savefig_kwargs: Mapping[str, Any]) -> Callable[[IO[Any]], None]:
    fmt = path.suffix.lstrip(".") or "png"
    return lambda f: figure.savefig(f, format=fmt, **savefig_kwargs)


def write_json(path: str | Path, data: Mapping[str, Any]) -> Path:
    """Write ``data`` as indented JSON, atomically."""
    return _atomic_write(path, _json_writer(data), binary=False)


def write_npz(path: str | Path, **arrays: Any) -> Path:
    """Write numpy arrays to an ``.npz`` archive, atomically."""
    return _atomic_write(path, _npz_writer(arrays), binary=True)


def _csv_writer(columns: Sequence[str], rows: Iterable[Sequence[Any]]) -> Callable[[IO[Any]], None]:

    def format_cell(cell: Any) -> Any:
        if isinstance(cell, (bool, np.bool_)):
            return "true" if cell else "false"
        if isinstance(cell, (float, np.floating)):
            return repr(float(cell))
        return cell

    materialised = [[format_cell(c) for c in row] for row in rows]

    def write(f: IO[Any]) -> None:
        writer = csv.writer(f)
        writer.writerow(columns)
        writer.writerows(materialised)

    return write


def write_csv(path: str | Path, columns: Sequence[str], rows: Iterable[Sequence[Any]]) -> Path:
    """Write a header row and data rows as CSV, atomically (floats with full precision)."""
    return _atomic_write(path, _csv_writer(columns, rows), binary=False)


def save_figure(path: str | Path, figure: Any, **savefig_kwargs: Any) -> Path:
    """Save a matplotlib figure atomically (format from the file name's suffix)."""
    path = Path(path)
    return _atomic_write(path, _figure_writer(path, figure, savefig_kwargs), binary=True)


class FileSet:
    """Files replaced together or not at all.

    Use as ``with FileSet() as files: files.write_json(a, ...); files.write_npz(b, ...)``: each call stages
    its file under a temporary name beside the target; leaving the block normally commits (renames every
    staged file into place, restoring the replaced ones if a rename fails), leaving it by an exception
    (an interrupt included) deletes the staged files and changes nothing.
    """

    def __init__(self) -> None:
        self.staged: list[tuple[str, Path]] = []

    def __enter__(self) -> "FileSet":
        return self

    def _add(self, path: str | Path, write: Callable[[IO[Any]], None], binary: bool) -> Path:
        path = Path(path)
        if path.is_dir():
            raise UserInputError(f"{path} is a folder: cannot write a file there")
        if any(target == path for _, target in self.staged):
            raise ValueError(f"{path} is written twice in one file set")
        self.staged.append((_stage(path, write, binary), path))
        return path

    def write_json(self, path: str | Path, data: Mapping[str, Any]) -> Path:
        return self._add(path, _json_writer(data), binary=False)

    def write_npz(self, path: str | Path, **arrays: Any) -> Path:
        return self._add(path, _npz_writer(arrays), binary=True)

    def write_csv(self, path: str | Path, columns: Sequence[str], rows: Iterable[Sequence[Any]]) -> Path:
        return self._add(path, _csv_writer(columns, rows), binary=False)

    def save_figure(self, path: str | Path, figure: Any, **savefig_kwargs: Any) -> Path:
        path = Path(path)
        return self._add(path, _figure_writer(path, figure, savefig_kwargs), binary=True)

    def write_bytes(self, path: str | Path, data: bytes) -> Path:
        return self._add(path, lambda f: f.write(data), binary=True)

    def discard(self) -> None:
        for temporary, _ in self.staged:
            if os.path.exists(temporary):
                os.unlink(temporary)
        self.staged = []

    def commit(self) -> list[Path]:
        """Rename every staged file into place; on a failure restore what was replaced and re-raise."""
        backups: list[tuple[str | None, Path]] = []
        try:
            for temporary, target in self.staged:
                backup = None
                if target.exists():
                    backup = f"{temporary}.previous"
                    os.link(target, backup)
                backups.append((backup, target))
                os.replace(temporary, target)
        except BaseException:
            for backup, target in backups:
                if backup is not None:
                    os.replace(backup, target)
                else:
                    target.unlink(missing_ok=True)
            self.discard()
            raise
        for backup, _ in backups:
            if backup is not None:
                os.unlink(backup)
        paths = [target for _, target in self.staged]
        self.staged = []
        return paths

    def __exit__(self, kind: Any, value: Any, traceback: Any) -> None:
        if kind is None:
            self.commit()
        else:
            self.discard()


def speed_label(speed_m_s: float) -> str:
    """``speed_m_s`` as it names a run folder (``v<label>``): ``10``, ``12.5``, or every digit the float
    needs where six significant digits would round it (``10.000001``), so that two different speeds never
    share a folder."""
    short = f"{speed_m_s:g}"
    return short if float(short) == speed_m_s else repr(float(speed_m_s))


def output_folder(path: str | Path, argument: str = "--out") -> Path:
    """``path`` as an output folder: created if missing, refused (one line naming ``argument``) if it is a
    file, cannot be created or is not writable.  Call it before any work."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UserInputError(f"{argument} {path} is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UserInputError(f"{argument} {path}: cannot create the folder ({error.strerror})") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise UserInputError(f"{argument} {path}: the folder is not writable")
    return path


def output_file(path: str | Path, argument: str = "--out") -> Path:
    """``path`` as an output file: its folder usable (see :func:`output_folder`), the path not a folder."""
    path = Path(path)
    if path.is_dir():
        raise UserInputError(f"{argument} {path} is a folder; give a file name")
    output_folder(path.parent if str(path.parent) else Path("."), argument)
    return path


class RunFolderLock:
    """An exclusive lock on a run folder (``.robur-opt.lock`` inside it) for the length of a ``with``
    block; a second process asking for it is refused with :class:`FolderInUseError` at once."""

    NAME = ".robur-opt.lock"

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.handle: IO[Any] | None = None

    def __enter__(self) -> "RunFolderLock":
        output_folder(self.folder)
        handle = open(self.folder / self.NAME, "a+")
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            handle.close()
            raise FolderInUseError(f"{self.folder} is in use by another robur-opt run ({holder}); wait for it "
                                   "to finish or choose another folder") from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()}")
        handle.flush()
        self.handle = handle
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.handle is not None:
            fcntl.flock(self.handle.fileno(), fcntl.LOCK_UN)
            self.handle.close()
            self.handle = None
