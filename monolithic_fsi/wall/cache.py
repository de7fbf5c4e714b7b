"""Disk cache of the assembled wall: what a cold build computes once, kept for the next run.

An entry is one ``.npz`` file (numpy arrays only, no pickle) in ``cache_dir() / "wall"``, named by
the SHA-256 of everything its arrays depend on (``key``): for the assembled wall the mesh arrays
in the mesh's own frame (nodes less their smallest coordinates, elements, named boundaries: a
mesh file's content, not its name, and not where the window sits: geometry.h_c0), the element,
nu, the Dirichlet set, and what does the arithmetic (``versions``: this package's version and the
digest of its wall code, scikit-fem, scipy, numpy, the machine), but not E: the matrices are
stored at E = 1 Pa and scaled exactly (elasticity.py, ``E_REF``), so one entry serves every E; for
the probe lines of the coupling the wall's key and the probed points in the frame; for the
response columns of the gap compliance (one solve each, at E = 1 Pa) the wall's key, the interface
and the load map's columns; for the gap compliance itself the coupled wall's stations, gap, slices,
probe lines and load map, h_c0, E and P_ext. A change of any of them is another entry, never a
stale one.

- **Atomic and concurrent**: an entry is written to a temporary file in the same directory and
  renamed into place (io.atomic_write_bytes), so a reader sees a whole entry or none; two processes
  that build the same key at once both write the same bytes and the last rename wins.
- **Checked**: an entry holds its own key, its format and a digest (``entry_digest``: SHA-256 of
  the key, the format and every array's name, dtype, shape and bytes). One that cannot be read
  (truncated, a CRC error of the zip, not a zip), holds another key or format, fails its digest
  (other numbers saved under the same key), lacks an array, or whose arrays do not fit what the
  caller knows (``discard``) is not used: an IntegrityWarning, the entry removed (where the
  directory allows it) and rebuilt. A cache that cannot be written (read-only, full) is skipped: a
  run never needs it. The digest finds damage and edits; it does not authenticate the writer
  (anyone who can write the directory can write an entry with a matching digest), so a cache
  shared between users trusts every user who can write it (docs/speed.md). Entries are read
  with ``allow_pickle=False``: an entry is numbers, never code.
- **Bounded**: after every write the entries beyond ``max_bytes()`` (default ``DEFAULT_MAX_MB``,
  ``$MFSI_CACHE_MAX_MB``) are removed, least recently used first (a hit touches its file).
- **Off**: ``$MFSI_NO_CACHE=1`` (tests, docs/speed.md) or the scene's ``wall.cache = false``.
- **The environment checked**: ``$MFSI_CACHE_DIR``, ``$MFSI_CACHE_MAX_MB`` and ``$MFSI_NO_CACHE``
  are checked like scene keys where they are read (``check_environment`` checks all three): a bad
  value is one InputError naming the variable and what it allows.

``clear()`` and ``info()`` are ``monolithic-fsi cache clear`` / ``cache info``. The factorization
itself is not stored: SuperLU's factor cannot be serialized, and refactorizing the cached matrix
gives the very same factor (docs/speed.md has the timings of each part).
"""
from __future__ import annotations

import functools
import hashlib
import io
import json
import math
import os
import stat
import time
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from ..foundation.errors import InputError, IntegrityWarning
from ..foundation.io import atomic_write_bytes

FORMAT = 2  # the layout of an entry (2: with its digest); a change makes every older entry a miss
SUBDIR = "wall"
SUFFIX = ".npz"
# An assumed size: about 25 default replica walls (13 MB each, with their probe lines 0.7 MB, the
# response columns 6.4 MB and a gap compliance 1.4 MB: docs/speed.md), room for a sweep over the
# mesh without filling a disk (a sweep over E or h_c0 adds a 1.4 MB gap compliance a point)
DEFAULT_MAX_MB = 512
STALE_TMP_S = 3600.0  # a writer's temporary file older than this is a leftover of a killed process


MB = 1024 * 1024
MAX_MB = 1e9  # the largest cap $MFSI_CACHE_MAX_MB accepts (a petabyte): any larger number is a typo
ENV_DIR, ENV_MAX_MB, ENV_OFF = "MFSI_CACHE_DIR", "MFSI_CACHE_MAX_MB", "MFSI_NO_CACHE"
_SWITCH = {"": False, "0": False, "false": False, "no": False, "off": False,
           "1": True, "true": True, "yes": True, "on": True}


def _check_directory(path: Path, what: str) -> Path:
    """``path`` (named by ``what``) is a directory or can be made one: InputError otherwise. A
    directory that cannot be written is allowed (a read-only shared cache: its entries are read,
    nothing is stored)."""
    if path.exists() and not path.is_dir():
        raise InputError(f"{what}: '{path}' exists and is not a directory; give a directory (made when the "
                         "cache is first written) or unset it")
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{what}: '{path}' cannot be created, '{parent}' is a file, not a directory")
    return path


def cache_dir() -> Path:
    """The user's cache directory of the package: ``$MFSI_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/monolithic_fsi``, else ``~/.cache/monolithic_fsi``. InputError naming the
    variable if it is a file (or under one)."""
    text = os.environ.get(ENV_DIR, "")
    if text.strip():
        return _check_directory(Path(text).expanduser(), f"${ENV_DIR}")
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    if xdg.strip():
        return _check_directory(Path(xdg).expanduser() / "monolithic_fsi", "$XDG_CACHE_HOME/monolithic_fsi")
    return Path.home() / ".cache" / "monolithic_fsi"


def disabled_by_env() -> bool:
    """True if ``$MFSI_NO_CACHE`` is 1, true, yes or on; False if it is unset, empty, 0, false,
    no or off (any case); InputError for anything else."""
    text = os.environ.get(ENV_OFF, "")
    try:
        return _SWITCH[text.strip().lower()]
    except KeyError:
        raise InputError(f"${ENV_OFF} = {text!r}: not one of the allowed values 1, true, yes, on (the wall cache "
                         "off) or 0, false, no, off, empty (on)") from None


def max_bytes() -> int:
    """The cap of the cache (bytes): ``$MFSI_CACHE_MAX_MB`` megabytes (a number in [0, MAX_MB]),
    else DEFAULT_MAX_MB; InputError for anything else (a word, inf, nan, a negative number)."""
    text = os.environ.get(ENV_MAX_MB, "").strip()
    if not text:
        return DEFAULT_MAX_MB * MB
    try:
        mb = float(text)
    except ValueError:
        mb = math.nan
    if not 0.0 <= mb <= MAX_MB:  # also nan
        raise InputError(f"${ENV_MAX_MB} = {text!r}: outside the allowed range [0, {MAX_MB:g}] (megabytes: the cap "
                         f"of the wall cache; unset: {DEFAULT_MAX_MB})")
    return int(mb * MB)


def check_environment() -> None:
    """Check the cache's environment variables ($MFSI_NO_CACHE, $MFSI_CACHE_MAX_MB,
    $MFSI_CACHE_DIR) before anything is computed: one InputError naming the first bad one."""
    disabled_by_env()
    max_bytes()
    _check_directory(cache_dir() / SUBDIR, "the wall cache's directory")


# The sources whose code computes an entry's arrays (the wall's modules and the replica's gap):
# their content is part of every key, so an edited checkout never reads what older code stored.
CODE = ("wall/*.py", "foundation/geometry.py")


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """SHA-256 of the sources in CODE (read once per process)."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(p for pattern in CODE for p in root.glob(pattern)):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def versions() -> dict[str, str]:
    """What an entry's arithmetic depends on besides its inputs: the versions of the package (and
    the digest of its wall code), scikit-fem, scipy and numpy, and the machine (numpy's SIMD
    kernels are chosen per processor: a cache shared by the nodes of a cluster keeps theirs apart)."""
    import platform

    import scipy
    import skfem

    from .. import __version__

    simd = (getattr(np, "__config__", None) and np.__config__.CONFIG.get("SIMD Extensions")) or {}
    return {"monolithic_fsi": __version__, "code": code_digest(), "scikit-fem": skfem.__version__,
            "scipy": scipy.__version__, "numpy": np.__version__, "machine": platform.machine(),
            "simd": ",".join(sorted(simd.get("found", []) or []))}


def _digest(h, a) -> None:
    a = np.ascontiguousarray(a)
    h.update(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())


def entry_digest(k: str, arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 (hex) of an entry's content: its key, the format and every array (name, dtype,
    shape, bytes), in name order. Stored in the entry and checked on every read."""
    h = hashlib.sha256(f"{FORMAT}:{k}".encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"\0{name}\0{a.dtype.str}{a.shape}".encode())
        h.update(a.reshape(-1).view(np.uint8) if a.size else b"")
    return h.hexdigest()


def key(kind: str, parts: dict, arrays: dict[str, np.ndarray] | None = None) -> str:
    """SHA-256 (hex) of an entry's kind, its JSON-able parts, its arrays and the versions."""
    h = hashlib.sha256()
    h.update(json.dumps({"format": FORMAT, "kind": kind, "versions": versions(), **parts},
                        sort_keys=True, default=str).encode())
    for name in sorted(arrays or {}):
        h.update(name.encode())
        _digest(h, arrays[name])
    return h.hexdigest()


def mesh_arrays(mesh) -> dict[str, np.ndarray]:
    """The arrays of a MeshHex that a wall depends on: nodes, elements, every named boundary."""
    out = {"p": np.asarray(mesh.p, dtype=float), "t": np.asarray(mesh.t, dtype=np.int64)}
    for name, facets in sorted((mesh.boundaries or {}).items()):
        out[f"boundary:{name}"] = np.asarray(facets, dtype=np.int64)
    return out


def float_text(v: float) -> str:
    """An exact, platform-independent text of a float (for keys)."""
    return float(v).hex()


# --------------------------------------------------------------------------- sparse <-> arrays

def pack_csr(prefix: str, M) -> dict[str, np.ndarray]:
    M = sp.csr_matrix(M)
    return {f"{prefix}.data": M.data, f"{prefix}.indices": M.indices, f"{prefix}.indptr": M.indptr,
            f"{prefix}.shape": np.array(M.shape, dtype=np.int64)}


def unpack_csr(prefix: str, arrays: dict) -> sp.csr_matrix:
    shape = tuple(int(n) for n in arrays[f"{prefix}.shape"])
    return sp.csr_matrix((arrays[f"{prefix}.data"], arrays[f"{prefix}.indices"], arrays[f"{prefix}.indptr"]),
                         shape=shape)


# --------------------------------------------------------------------------- the store

@dataclass
class Stats:
    hits: int = 0
    misses: int = 0
    rebuilt_corrupt: int = 0
    writes: int = 0


STATS = Stats()  # of this process (the benchmark and the tests read it)


def _warn(message: str) -> None:
    warnings.warn(message, IntegrityWarning, stacklevel=3)


class WallCache:
    """The entries in ``directory`` (default: cache_dir() / 'wall'). ``warn(message)`` reports an
    entry that is not used (default: an IntegrityWarning)."""

    def __init__(self, directory: str | Path | None = None, cap_bytes: int | None = None, warn=None):
        self.directory = Path(directory) if directory is not None else cache_dir() / SUBDIR
        self.cap_bytes = max_bytes() if cap_bytes is None else int(cap_bytes)
        self.warn = warn or _warn

    def path(self, k: str) -> Path:
        return self.directory / f"{k[:40]}{SUFFIX}"

    def load(self, k: str, required: tuple[str, ...] = ()) -> dict[str, np.ndarray] | None:
        """The arrays of entry ``k``, or None: a miss, or an entry that fails a check (another key
        or format, its digest, a missing array: removed, with a warning)."""
        path = self.path(k)
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {name: z[name] for name in z.files}
        except (ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:  # truncated, CRC, not a zip
            return self._corrupt(path, f"unreadable ({type(exc).__name__}: truncated or damaged)")
        except OSError:  # no such entry (or no such directory, or not readable): a miss
            STATS.misses += 1
            return None
        meta = {name: arrays.pop(name, None) for name in ("_key", "_format", "_digest")}
        try:
            if meta["_key"] is None or str(meta["_key"]) != k:
                return self._corrupt(path, "it holds the arrays of another key")
            if meta["_format"] is None or int(meta["_format"]) != FORMAT:
                return self._corrupt(path, f"another format (this version reads format {FORMAT})")
            if meta["_digest"] is None or str(meta["_digest"]) != entry_digest(k, arrays):
                return self._corrupt(path, "its arrays do not match its digest (edited or damaged)")
        except (TypeError, ValueError):  # a _key, _format or _digest that is not a scalar
            return self._corrupt(path, "its key, format or digest is not readable")
        missing = [r for r in required if r not in arrays]
        if missing:
            return self._corrupt(path, f"missing the arrays {missing}")
        try:
            os.utime(path)  # least recently used: the mtime is the last use
        except OSError:
            pass
        STATS.hits += 1
        return arrays

    def _corrupt(self, path: Path, why: str):
        STATS.rebuilt_corrupt += 1
        STATS.misses += 1
        self.warn(f"wall cache entry {path}: {why}; not used, rebuilt")
        try:
            path.unlink(missing_ok=True)
        except OSError:  # another user's entry in a shared cache: left, and rewritten by the rebuild if allowed
            pass
        return None

    def discard(self, k: str, why: str = "its arrays do not fit the wall it is keyed for") -> None:
        """Remove entry ``k`` (one that was read but does not fit what it is keyed for), with a
        warning."""
        STATS.rebuilt_corrupt += 1
        self.warn(f"wall cache entry {self.path(k)}: {why}; not used, rebuilt")
        try:
            self.path(k).unlink(missing_ok=True)
        except OSError:
            pass

    def store(self, k: str, arrays: dict[str, np.ndarray]) -> Path | None:
        """Write entry ``k`` atomically, then evict beyond the cap. A cache that cannot be written
        (read-only home, full disk) is skipped: the run does not need it."""
        buf = io.BytesIO()
        np.savez(buf, _key=np.array(k), _format=np.array(FORMAT), _digest=np.array(entry_digest(k, arrays)), **arrays)
        try:
            path = atomic_write_bytes(self.path(k), buf.getvalue())
        except OSError:
            return None
        STATS.writes += 1
        self.evict(keep=path)
        return path

    def entries(self) -> list[Path]:
        try:
            return sorted(p for p in self.directory.iterdir() if p.suffix == SUFFIX and not p.name.startswith("."))
        except (FileNotFoundError, NotADirectoryError):
            return []

    def _temporary(self) -> list[Path]:
        try:
            return [p for p in self.directory.iterdir() if p.name.startswith(".") and p.name.endswith(".tmp")]
        except (FileNotFoundError, NotADirectoryError):
            return []

    def evict(self, keep: Path | None = None) -> list[Path]:
        """Remove the least recently used entries until the rest fit in the cap (``keep``, the
        entry just written, stays), and temporary files of killed writers. Returns the removed."""
        removed = []
        now = time.time()
        for tmp in self._temporary():
            try:
                if now - tmp.stat().st_mtime > STALE_TMP_S:
                    tmp.unlink(missing_ok=True)
            except OSError:
                pass
        sized = []
        for p in self.entries():
            try:
                st = p.stat()
            except FileNotFoundError:  # removed by another process meanwhile
                continue
            sized.append((st.st_mtime, p, st.st_size))
        total = sum(s for _, _, s in sized)
        for _, p, size in sorted(sized, key=lambda e: (e[0], e[1].name)):
            if total <= self.cap_bytes:
                break
            if keep is not None and p == keep:
                continue
            p.unlink(missing_ok=True)
            removed.append(p)
            total -= size
        return removed

    def writable_by_others(self) -> bool:
        """Whether other users can write the cache's directory (group or others may write it): a
        shared cache, whose entries are trusted from all of them."""
        try:
            mode = self.directory.stat().st_mode
        except OSError:
            return False
        return bool(mode & (stat.S_IWGRP | stat.S_IWOTH))

    def info(self) -> dict:
        """Where the cache is, its entries and their total size, the cap, whether others can write it."""
        sizes = []
        for p in self.entries():
            try:
                sizes.append(p.stat().st_size)
            except FileNotFoundError:
                pass
        return {"directory": str(self.directory), "entries": len(sizes), "bytes": int(sum(sizes)),
                "cap_bytes": self.cap_bytes, "disabled_by_env": disabled_by_env(),
                "writable_by_others": self.writable_by_others()}

    def clear(self) -> int:
        """Remove every entry (and temporary file) this user may remove; returns how many entries
        were removed (``entries()`` lists those left, e.g. other users' in a shared cache)."""
        n = 0
        for p in self.entries():
            try:
                p.unlink(missing_ok=True)
                n += 1
            except OSError:
                pass
        for p in self._temporary():
            try:
                p.unlink(missing_ok=True)
            except OSError:
                pass
        try:
            self.directory.rmdir()
        except OSError:
            pass
        return n


def default_cache(enabled: bool = True) -> WallCache | None:
    """The user's wall cache, or None when ``enabled`` is false or ``$MFSI_NO_CACHE`` is set."""
    return WallCache() if enabled and not disabled_by_env() else None
