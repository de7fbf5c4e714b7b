"""Nothing stored is trusted on its name alone, and the sweep's cluster admits only its own client.

- Sweep records: a record edited in place, truncated, without its digest, with an empty result,
  under another key, or changed with its digest recomputed (caught by the store's manifest) is not
  served: one warning names it, the point is evaluated again, and the rerun gives the record of a
  clean run.
- Wall-cache entries: an entry rewritten as a valid npz with other numbers, and the entry of
  another key under this key's name, are rebuilt with a warning: the displacements of a clean
  build, bit for bit.
- The local Dask cluster: its scheduler speaks TLS with credentials made for it, so a client
  without them (plain TCP, other TLS credentials, TLS without a certificate) is refused while the
  sweep's own client works; a remote scheduler is reached with the user's security settings.
- A scheduler address that is not Dask (an HTTP server, a service that replies at once, garbage
  bytes): exit 2 within seconds, one message, nothing written.
"""
from __future__ import annotations

import asyncio
import copy
import hashlib
import json
import shutil
import socket
import ssl
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from helpers import paper_mesh_spec
from monolithic_fsi.foundation.errors import InputError
from monolithic_fsi.studies import sweep as S
from monolithic_fsi.studies.sweep import engine as sweep_engine
from monolithic_fsi.studies.sweep.store import record_digest
from monolithic_fsi.wall import elasticity as E
from monolithic_fsi.wall.cache import STATS, IntegrityWarning, WallCache
from monolithic_fsi.wall.mesh import shell_mesh

RIGID = ["wall.model='rigid'", "flow.model='bernoulli'", "loading.steps=3"]  # milliseconds a point
SMALL = dict(n_circ=4, n_axial=3, n_thick=2)
LATEX = E.Material(1.68e6, 0.45)


def timeless(result: dict) -> dict:
    """A run task's result without what differs between two evaluations of the same point."""
    r = copy.deepcopy(result)
    for k in ("wall_time_s", "build_s", "models_reused"):
        r.pop(k)
    r["totals"].pop("wall_time_s")
    return r


def _main(argv) -> int:
    from monolithic_fsi import commands

    return commands.main(argv)


# ---- sweep records ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """A store of two points of the run task, computed once, and its records."""
    sweep = S.prepare_sweep(None, RIGID, S.parse_grid(["loading.Pe_max=300,500"]))
    directory = tmp_path_factory.mktemp("clean") / "store"
    result = S.run_sweep(sweep, directory, serial=True)
    assert result.counts()["ok"] == 2
    return sweep, directory, {p.key: result.record(p) for p in sweep.points}


def _rewrite(store: Path, key: str, rec: dict, *, digest: bool, manifest: bool) -> None:
    """Write ``rec`` as the record of ``key``; with ``digest`` its digest recomputed, with
    ``manifest`` the manifest's SHA-256 of it too (an editor who knows both)."""
    if digest:
        rec = {**rec, "digest": record_digest(rec)}
    data = (json.dumps(rec, indent=1) + "\n").encode()
    (store / "points" / f"{key}.json").write_bytes(data)
    if manifest:
        m = json.loads((store / "manifest.json").read_text())
        for f in m["files"]:
            if f["name"] == f"points/{key}.json":
                f.update(bytes=len(data), sha256=hashlib.sha256(data).hexdigest())
        (store / "manifest.json").write_text(json.dumps(m))


def _edited(store, key, rec):  # a number changed by hand, the digest left as it was
    rec = copy.deepcopy(rec)
    rec["result"]["curves"]["A_c"][0] *= 1.1
    _rewrite(store, key, rec, digest=False, manifest=False)


def _edited_with_digest(store, key, rec):  # ... and its digest recomputed: the manifest still knows
    rec = copy.deepcopy(rec)
    rec["result"]["curves"]["A_c"][0] *= 1.1
    _rewrite(store, key, rec, digest=True, manifest=False)


def _truncated(store, key, rec):
    path = store / "points" / f"{key}.json"
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _no_digest(store, key, rec):
    _rewrite(store, key, {k: v for k, v in rec.items() if k != "digest"}, digest=False, manifest=True)


def _empty_result(store, key, rec):  # "result": {} with a digest and a manifest that agree
    _rewrite(store, key, {**rec, "result": {}}, digest=True, manifest=True)


def _empty_curves(store, key, rec):
    _rewrite(store, key, {**rec, "result": {**rec["result"], "curves": {"Pe": [1.0]}}}, digest=True, manifest=True)


def _failed_with_result(store, key, rec):
    _rewrite(store, key, {**rec, "status": "failed"}, digest=True, manifest=True)


def _other_key(store, key, rec):  # the other point's record under this point's name
    other = next(p for p in (store / "points").glob("*.json") if p.stem != key)
    _rewrite(store, key, json.loads(other.read_text()), digest=False, manifest=True)


def _not_an_object(store, key, rec):
    _rewrite(store, key, [rec], digest=False, manifest=True)


DAMAGE = {
    _edited: "its digest does not match its content",
    _edited_with_digest: "differs from the one the store's manifest lists",
    _truncated: "not JSON",
    _no_digest: "it has no digest",
    _empty_result: "its result lacks scene",
    _empty_curves: "its result's curves lack the lists Ps",
    _failed_with_result: "a point stored as failed without an error",
    _other_key: "it is the record of the key",
    _not_an_object: "not a JSON object",
}


@pytest.mark.parametrize("damage", list(DAMAGE), ids=lambda f: f.__name__.strip("_"))
def test_a_damaged_record_is_evaluated_again_with_a_warning(clean, tmp_path, damage):
    sweep, directory, records = clean
    store = tmp_path / "store"
    shutil.copytree(directory, store)
    point = sweep.points[1]
    damage(store, point.key, records[point.key])
    warnings = []
    for attempt in range(2):  # the rerun replaces the record; the next run serves it without a word
        result = S.run_sweep(sweep, S.Store(store, warn=warnings.append), serial=True)
        assert result.counts()["ok"] == 2
        for p in sweep.points:
            assert timeless(result.record(p)["result"]) == timeless(records[p.key]["result"])
        if attempt == 0:
            assert (result.evaluated, result.reused) == (1, 1)
            assert len(warnings) == 1 and f"points/{point.key}.json" in warnings[0], warnings
            assert DAMAGE[damage] in warnings[0] and "evaluated again" in warnings[0], warnings
        else:
            assert (result.evaluated, result.reused) == (0, 2) and len(warnings) == 1
    stored = json.loads((store / "points" / f"{point.key}.json").read_text())
    assert S.store.check_record(stored, point.key, sweep.task) == ""
    listed = {f["name"]: f["sha256"] for f in json.loads((store / "manifest.json").read_text())["files"]}
    data = (store / "points" / f"{point.key}.json").read_bytes()
    assert listed[f"points/{point.key}.json"] == hashlib.sha256(data).hexdigest()


def test_the_command_warns_even_when_quiet_and_never_shows_a_traceback(clean, tmp_path, capsys):
    """The example of the issue: "result": {} gave KeyError 'curves' on every rerun."""
    sweep, directory, records = clean
    store = tmp_path / "store"
    shutil.copytree(directory, store)
    key = sweep.points[0].key
    _empty_result(store, key, records[key])
    argv = ["sweep", *sum((["--set", s] for s in RIGID), []), "--grid", "loading.Pe_max=300,500", "--store",
            str(store), "--serial", "-q"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert _main(argv) == 0
        assert "Traceback" not in capsys.readouterr().err
        assert [str(w.message) for w in caught if w.category is IntegrityWarning] == [
            f"--store '{store}': points/{key}.json: its result lacks scene, scene_hash, method, flow_model, "
            "complete, converged, unconverged_steps, curves, totals, warnings; not used, the point is evaluated "
            "again"]
        caught.clear()
        assert _main(argv) == 0 and not [w for w in caught if w.category is IntegrityWarning]


def test_many_damaged_records_are_warned_ten_then_counted(tmp_path):
    values = ",".join(str(100 + 10 * i) for i in range(12))
    sweep = S.prepare_sweep(None, RIGID, S.parse_grid([f"loading.Pe_max={values}"]))
    S.run_sweep(sweep, tmp_path / "s", serial=True)
    for path in (tmp_path / "s" / "points").glob("*.json"):
        _truncated(tmp_path / "s", path.stem, None)
    warnings = []
    result = S.run_sweep(sweep, S.Store(tmp_path / "s", warn=warnings.append), serial=True)
    assert (result.evaluated, result.reused) == (12, 0) and result.counts()["ok"] == 12
    assert len(warnings) == 11 and all("not JSON" in w for w in warnings[:10])
    assert "2 more records not used" in warnings[10]


def test_a_manifest_that_cannot_be_read_leaves_the_records_to_their_digests(clean, tmp_path):
    sweep, directory, records = clean
    store = tmp_path / "store"
    shutil.copytree(directory, store)
    (store / "manifest.json").write_text("{not json")
    warnings = []
    result = S.run_sweep(sweep, S.Store(store, warn=warnings.append), serial=True)
    assert (result.evaluated, result.reused) == (0, 2)
    assert len(warnings) == 1 and "manifest.json cannot be read" in warnings[0]
    assert json.loads((store / "manifest.json").read_text())["complete"]  # written anew


def test_the_manifest_never_lists_a_digest_its_record_lacks(clean, tmp_path):
    """A listed record that is rewritten (a failed point evaluated again) is first dropped from
    the manifest: a process killed between the two writes leaves a store whose every record reads."""
    sweep, directory, records = clean
    store = S.Store(shutil.copytree(directory, tmp_path / "store"))
    point = sweep.points[0]
    rec = store.read(point.key, sweep.task)
    new = {k: v for k, v in rec.items() if k != "digest"}
    new["finished_utc"] = "2000-01-01T00:00:00+00:00"
    store.write_point(new)  # ... and no summary after it (killed)
    listed = {f["name"] for f in json.loads((store.directory / "manifest.json").read_text())["files"]}
    assert f"points/{point.key}.json" not in listed and f"points/{sweep.points[1].key}.json" in listed
    fresh = S.Store(store.directory)
    assert fresh.read(point.key, sweep.task)["finished_utc"] == new["finished_utc"] and not fresh.rejected


# ---- wall-cache entries -------------------------------------------------------------------------
def _build(mesh, material=LATEX, cache=None):
    return E.WallModel(mesh, material, "hex1", cache=cache)


def _solve(model):
    return model.solve(model.water_load(300.0) + model.air_load(lambda x, y, z: 80.0 * (1 + 30.0 * z)))


def _arrays(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def test_a_cache_entry_with_other_numbers_is_rebuilt_with_a_warning(tmp_path):
    """A valid npz under the same key, its stiffness scaled (what made A_c 30.65 mm^2 instead of
    28.20): its digest fails; the rebuilt wall solves as an uncached one, bit for bit."""
    mesh = shell_mesh(paper_mesh_spec(**SMALL))
    clean = _solve(_build(mesh))
    warnings = []
    cache = WallCache(tmp_path, warn=warnings.append)
    _build(mesh, cache=cache)
    (path,) = cache.entries()
    arrays = _arrays(path)
    arrays["K.data"] = arrays["K.data"] * 1.1  # _key, _format and _digest as they were
    np.savez(path, **arrays)  # np.savez keeps the name: path ends with .npz
    assert path.exists() and len(cache.entries()) == 1
    rebuilt = _build(mesh, cache=cache)
    assert not rebuilt.cache_hit and np.array_equal(_solve(rebuilt), clean)
    assert len(warnings) == 1 and str(path) in warnings[0] and "do not match its digest" in warnings[0]
    again = _build(mesh, cache=cache)
    assert again.cache_hit and np.array_equal(_solve(again), clean) and len(warnings) == 1


def test_the_entry_of_another_key_under_this_name_is_rebuilt_with_a_warning(tmp_path):
    """Another wall's entry (whole, its own digest valid) copied over this wall's: refused by the
    key it holds, with an IntegrityWarning (the default)."""
    mesh = shell_mesh(paper_mesh_spec(**SMALL))
    soft = E.Material(1.2e6, 0.4)  # another nu: another wall (E alone is not in the key: docs/speed.md)
    clean = _solve(_build(mesh, soft))
    cache = WallCache(tmp_path)
    latex = _build(mesh, cache=cache)
    before = STATS.rebuilt_corrupt
    softer = _build(mesh, soft, cache=cache)
    shutil.copyfile(cache.path(latex.cache_key), cache.path(softer.cache_key))
    with pytest.warns(IntegrityWarning, match="wall cache entry .*: it holds the arrays of another key"):
        rebuilt = _build(mesh, soft, cache=cache)
    assert not rebuilt.cache_hit and np.array_equal(_solve(rebuilt), clean)
    assert STATS.rebuilt_corrupt == before + 1
    assert _build(mesh, cache=cache).cache_hit  # the latex entry itself is untouched


# ---- the local cluster ---------------------------------------------------------------------------
async def _dask_connect(address: str, **connection_args):
    from distributed.comm import connect

    comm = await connect(address, timeout=3, **connection_args)
    await comm.close()


def _refused(address: str, **connection_args) -> bool:
    """Whether Dask's own connect (with its handshake) to ``address`` fails, within 10 s."""
    try:
        asyncio.run(asyncio.wait_for(_dask_connect(address, **connection_args), 10))
    except (OSError, asyncio.TimeoutError):  # Dask's CommClosedError is an OSError
        return True
    return False


def _tls_without_certificate(host: str, port: int) -> bytes:
    """What a TLS client without a certificate (verifying nothing) reads from the scheduler."""
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    ctx.check_hostname, ctx.verify_mode = False, ssl.CERT_NONE
    with socket.create_connection((host, port), timeout=5) as raw:
        try:
            with ctx.wrap_socket(raw) as tls:
                return tls.recv(8)
        except (ssl.SSLError, OSError):
            return b""


def test_the_local_cluster_refuses_a_foreign_client_and_serves_its_own(tmp_path):
    from distributed import Security
    from distributed.comm.addressing import get_address_host_port

    with S.Engine(workers=1) as engine:
        address = engine.cluster.scheduler_address
        assert address.startswith("tls://127.0.0.1:")
        host, port = get_address_host_port(address)
        assert _refused(f"tcp://{host}:{port}")  # plain TCP: the scheduler wants TLS
        other = Security.temporary()
        assert _refused(address, **other.get_connection_args("client"))  # credentials of another cluster
        trusting = Security(tls_ca_file=engine.cluster.security.tls_ca_file, tls_client_cert=other.tls_client_cert,
                            tls_client_key=other.tls_client_key, require_encryption=True)
        assert _refused(address, **trusting.get_connection_args("client"))  # knows the certificate, not the key
        assert _tls_without_certificate(host, port) == b""  # TLS without the cluster's certificate
        with pytest.raises(InputError, match="no TLS credentials"):
            S.Engine(scheduler=address).start()  # a remote scheduler without the user's settings
        assert not _refused(address, **engine.cluster.security.get_connection_args("client"))

        assert engine.client.submit(sum, [1, 2]).result() == 3  # the sweep's own client
        sweep = S.prepare_sweep(None, RIGID, S.parse_grid(["loading.Pe_max=300"]))
        assert S.run_sweep(sweep, tmp_path / "s", engine=engine).counts()["ok"] == 1
        with S.Engine(scheduler=address, security=engine.cluster.security) as remote:  # with the credentials
            assert remote.worker_count() == 1 and remote.client.submit(sum, [2, 3]).result() == 5


# ---- a scheduler address that is not Dask ---------------------------------------------------------
class _Server:
    """A TCP server on 127.0.0.1 that answers each connection with ``reply`` (at once, or after
    the client's first bytes with ``after_request``), then closes it; ``stop`` ends it."""

    def __init__(self, reply: bytes, after_request: bool = False):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.sock.settimeout(0.2)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.reply, self.after_request, self.done = reply, after_request, threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        deadline = time.monotonic() + 60  # bounded: the server stops by itself
        while not self.done.is_set() and time.monotonic() < deadline:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                continue
            with conn:
                conn.settimeout(10)
                try:
                    if self.after_request and not conn.recv(1024):
                        continue  # the client left without a request: nothing to answer
                    conn.sendall(self.reply)
                    conn.recv(1024)  # until the client closes
                except OSError:
                    pass

    def stop(self):
        self.done.set()
        self.thread.join(5)
        self.sock.close()


NOT_DASK = {
    "http server": (b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n", True),  # waits for a request
    "http-like reply": (b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n", False),
    "garbage": (bytes(range(255, 0, -1)) * 4, False),  # its first 8 bytes claim 1.8e19 bytes
    "framed garbage": ((40).to_bytes(8, "little") + (2).to_bytes(8, "little") + b"\x07" * 32, False),
}


@pytest.mark.parametrize("kind", list(NOT_DASK))
def test_a_scheduler_address_that_is_not_dask_is_refused_at_once(tmp_path, capsys, monkeypatch, kind):
    monkeypatch.chdir(tmp_path)
    server = _Server(*NOT_DASK[kind])
    try:
        t0 = time.monotonic()
        code = _main(["sweep", *sum((["--set", s] for s in RIGID), []), "--grid", "loading.Pe_max=300,500",
                      "--store", str(tmp_path / "store"), "--scheduler", server.address])
        elapsed = time.monotonic() - t0
    finally:
        server.stop()
    out, err = capsys.readouterr()
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert code == 2 and len(lines) == 1 and not out, err
    assert f"--scheduler '{server.address}': not a Dask scheduler" in lines[0]
    assert elapsed < 10  # the probe waits HANDSHAKE_TIMEOUT_S at most, never a Dask client's minutes
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # nothing written


def test_a_real_scheduler_passes_the_probe():
    """The probe against Dask's own handshake (a scheduler of this process, plain TCP)."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=0, processes=False, dashboard_address=None, protocol="tcp://") as cluster:
        sweep_engine.probe_scheduler(cluster.scheduler_address)
