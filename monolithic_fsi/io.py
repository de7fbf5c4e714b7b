"""Atomic writing of results: a file is written to a temporary name in the same directory and
renamed into place, so a reader never sees a half-written file (even if the run is killed)."""
from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from .errors import InputError


def check_writable_dir(path: str | Path, what: str) -> None:
    """InputError naming ``what`` unless ``path`` is a writable directory or can be made one
    (checked before anything is computed; nothing is created here)."""
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise InputError(f"{what} '{p}': exists and is not a directory; give a directory")
        if not os.access(p, os.W_OK | os.X_OK):
            raise InputError(f"{what} '{p}': the directory is not writable")
        return
    parent = p.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{what} '{p}': cannot be created, '{parent}' is a file, not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{what} '{p}': cannot be created, '{parent}' is not writable")


def check_writable_file(path: str | Path, what: str) -> None:
    """InputError naming ``what`` unless a file can be written at ``path`` (not a directory, in a
    directory that is writable or can be made)."""
    p = Path(path)
    if p.is_dir() or str(path).endswith(os.sep):
        raise InputError(f"{what} '{p}': is a directory; give a file name")
    check_writable_dir(p.parent, f"{what}: the directory of")


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes it private; results are ordinary files
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode())


def _jsonable(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.bool_):
        return bool(obj)
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def atomic_write_json(path: str | Path, data) -> Path:
    return atomic_write_text(path, json.dumps(data, indent=1, default=_jsonable, allow_nan=False) + "\n")


def atomic_write_csv(path: str | Path, header: list[str], rows: list[list]) -> Path:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return atomic_write_text(path, buf.getvalue())


def atomic_savefig(fig, path: str | Path, **kwargs) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format=Path(path).suffix.lstrip(".") or "png", **kwargs)
    return atomic_write_bytes(path, buf.getvalue())


def atomic_write_files(path: str | Path, write) -> Path:
    """Atomically write a file whose writer may also produce sidecar files (XDMF + HDF5).

    ``write(tmp_path)`` writes into a private temporary directory next to ``path`` under the
    final file name; every file it produced is then renamed into place, the main file last.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmpdir = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}."))
    try:
        write(tmpdir / path.name)
        for produced in sorted(tmpdir.iterdir(), key=lambda p: p.name == path.name):
            os.replace(produced, path.parent / produced.name)
    finally:
        for leftover in tmpdir.iterdir():
            leftover.unlink()
        tmpdir.rmdir()
    return path


class FileSet:
    """The files of one result set (a run's JSON, CSV, plots and fields), written as a set.

    Writers write into ``staging``, a private directory beside the target directory; ``commit``
    then moves every file into place and writes the manifest ``NAME.manifest.json`` last (the
    list of the set's files with their sizes and SHA-256, and the provenance). Files of the
    previous set of the same name that the new one does not have (listed in its manifest, or
    matching ``stale``, glob patterns of numbered series) are removed, so a directory never holds
    a mix of two runs. If the writers fail, nothing is moved: the previous set stays whole. Use it
    as a context manager: it commits on success and discards the staging directory on an error.
    """

    def __init__(self, directory: str | Path, name: str, manifest: dict | None = None,
                 stale: tuple[str, ...] = ()):
        self.directory = Path(directory)
        self.name = name
        self.manifest = dict(manifest or {})
        self.stale = stale
        self.directory.mkdir(parents=True, exist_ok=True)
        self.staging = Path(tempfile.mkdtemp(dir=self.directory, prefix=f".{name}.staging-"))
        self.committed: list[Path] = []

    @property
    def manifest_path(self) -> Path:
        return self.directory / f"{self.name}.manifest.json"

    def _previous_files(self) -> set[str]:
        old = set()
        try:
            old = {f["name"] for f in json.loads(self.manifest_path.read_text()).get("files", [])}
        except (OSError, ValueError, TypeError, KeyError):
            pass
        for pattern in self.stale:
            old |= {p.name for p in self.directory.glob(pattern)}
        return old

    def commit(self) -> list[Path]:
        """Move the staged files into place, the manifest last; returns their paths."""
        import hashlib

        produced = sorted(p for p in self.staging.iterdir() if p.is_file())
        entries = [{"name": p.name, "bytes": p.stat().st_size,
                    "sha256": hashlib.sha256(p.read_bytes()).hexdigest()} for p in produced]
        old = self._previous_files() - {p.name for p in produced} - {self.manifest_path.name}
        for p in produced:
            os.chmod(p, 0o644)
            os.replace(p, self.directory / p.name)
        for name in old:
            (self.directory / name).unlink(missing_ok=True)
        data = {"schema": "monolithic_fsi.manifest", "set": self.name, **self.manifest, "files": entries}
        atomic_write_json(self.manifest_path, data)
        self.staging.rmdir()
        self.committed = [self.directory / p.name for p in produced] + [self.manifest_path]
        return self.committed

    def discard(self) -> None:
        import shutil

        shutil.rmtree(self.staging, ignore_errors=True)

    def __enter__(self) -> "FileSet":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.discard()
