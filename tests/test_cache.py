"""The disk cache: content keys, corrupt and stale entries rebuilt (never trusted), concurrent writers."""
from __future__ import annotations

import multiprocessing as mp

import numpy as np
import pytest

from arcnav.cache import DiskCache, content_key, pack_arrays, unpack_arrays


def _arrays(v):
    return pack_arrays({"a": np.asarray(v, dtype=float)})


def _decode(b):
    return unpack_arrays(b, ["a"])["a"]


def test_keys_depend_on_every_input():
    k = content_key("fp", 1, {"x": 0.1, "lib": b"abc"})
    assert k == content_key("fp", 1, {"lib": b"abc", "x": 0.1})   # order does not matter
    assert k != content_key("fp", 2, {"x": 0.1, "lib": b"abc"})   # format version
    assert k != content_key("tb", 1, {"x": 0.1, "lib": b"abc"})   # kind
    assert k != content_key("fp", 1, {"x": 0.1000000000001, "lib": b"abc"})   # exact floats
    assert k != content_key("fp", 1, {"x": 0.1, "lib": b"abd"})
    a = np.arange(6.0)
    assert content_key("fp", 1, a) != content_key("fp", 1, a.reshape(2, 3))
    with pytest.raises(TypeError):
        content_key("fp", 1, object())


def test_hit_after_miss_and_disabled_cache_builds_every_time(tmp_path):
    c = DiskCache(tmp_path)
    calls = []
    build = lambda: calls.append(1) or np.arange(4.0)  # noqa: E731
    for _ in range(3):
        v = c.get_or_build("t", 1, {"k": 1}, build, _arrays, _decode)
        np.testing.assert_array_equal(v, np.arange(4.0))
    assert (c.hits, c.misses, len(calls)) == (2, 1, 1)
    off = DiskCache(None)
    for _ in range(2):
        off.get_or_build("t", 1, {"k": 1}, build, _arrays, _decode)
    assert len(calls) == 3 and not off.enabled


@pytest.mark.parametrize("damage", ["truncate", "flip", "empty", "other_key", "bad_payload"])
def test_damaged_entries_are_rebuilt_never_trusted(tmp_path, damage):
    c = DiskCache(tmp_path)
    c.get_or_build("t", 1, {"k": 1}, lambda: np.arange(4.0), _arrays, _decode)
    path = c.path_of("t", content_key("t", 1, {"k": 1}))
    raw = path.read_bytes()
    if damage == "truncate":
        path.write_bytes(raw[:-7])
    elif damage == "flip":
        path.write_bytes(raw[:-3] + bytes([raw[-3] ^ 0xFF]) + raw[-2:])
    elif damage == "empty":
        path.write_bytes(b"")
    elif damage == "other_key":   # a valid entry of another key copied into this name
        c.get_or_build("t", 1, {"k": 2}, lambda: np.arange(9.0), _arrays, _decode)
        path.write_bytes(c.path_of("t", content_key("t", 1, {"k": 2})).read_bytes())
    else:   # a consistent entry whose payload the decoder refuses
        import hashlib  # noqa: PLC0415

        from arcnav.cache import _HEADER, _MAGIC  # noqa: PLC0415

        data = b"not an npz"
        key = content_key("t", 1, {"k": 1})
        path.write_bytes(_HEADER.pack(_MAGIC, key, hashlib.sha256(data).digest(), len(data)) + data)
    c2 = DiskCache(tmp_path)
    v = c2.get_or_build("t", 1, {"k": 1}, lambda: np.arange(4.0) + 1, _arrays, _decode)
    np.testing.assert_array_equal(v, np.arange(4.0) + 1)   # rebuilt, not the damaged value
    assert c2.rejected == 1
    c3 = DiskCache(tmp_path)
    np.testing.assert_array_equal(c3.get_or_build("t", 1, {"k": 1}, lambda: None, _arrays, _decode), np.arange(4.0) + 1)
    assert c3.hits == 1


def test_an_unwritable_cache_does_not_stop_the_work(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    c = DiskCache(blocker / "cache")   # its parent is a file: nothing can be created there
    v = c.get_or_build("t", 1, {"k": 1}, lambda: np.arange(3.0), _arrays, _decode)
    np.testing.assert_array_equal(v, np.arange(3.0))


def _worker(root, n, out):
    c = DiskCache(root)
    got = []
    for i in range(n):
        v = c.get_or_build("t", 1, {"k": i % 5}, lambda i=i: np.full(20000, float(i % 5)), _arrays, _decode)
        got.append(bool(np.all(v == float(i % 5))))
    out.put((all(got), c.rejected))


def test_concurrent_processes_never_read_a_half_written_entry(tmp_path):
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    procs = [ctx.Process(target=_worker, args=(str(tmp_path), 40, q)) for _ in range(4)]
    for p in procs:
        p.start()
    results = [q.get(timeout=120) for _ in procs]
    for p in procs:
        p.join()
    assert all(ok for ok, _ in results)
    assert sum(rej for _, rej in results) == 0
    assert not list(tmp_path.rglob("*.tmp*"))


# -- cooperative builds (get_or_build_shared) -------------------------------------------------------------------

def _shared_worker(root, n, barrier, log_dir, out):
    import os
    import time
    from pathlib import Path

    c = DiskCache(root)

    def build(i):
        (Path(log_dir) / f"{i}.{os.getpid()}").write_text("")   # who built what
        time.sleep(0.05)
        return np.full(5, float(i))

    barrier.wait()
    vals = c.get_or_build_shared("t", 1, [({"k": i}, (lambda i=i: build(i))) for i in range(n)], _arrays, _decode)
    out.put([float(v[0]) for v in vals])


def test_processes_that_need_the_same_entries_share_the_building(tmp_path):
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    barrier = ctx.Barrier(3)
    logs = tmp_path / "logs"
    logs.mkdir()
    n = 24
    procs = [ctx.Process(target=_shared_worker, args=(str(tmp_path / "c"), n, barrier, str(logs), q)) for _ in range(3)]
    for p in procs:
        p.start()
    results = [q.get(timeout=120) for _ in procs]
    for p in procs:
        p.join()
    assert all(r == [float(i) for i in range(n)] for r in results)     # every process has every value, in order
    built = [f.name.split(".") for f in logs.iterdir()]
    assert sorted(int(i) for i, _ in built) == list(range(n))          # each entry built exactly once
    per_process = {}
    for _, pid in built:
        per_process[pid] = per_process.get(pid, 0) + 1
    assert len(per_process) >= 2 and max(per_process.values()) < n     # and the work was shared
    assert not list((tmp_path / "c").rglob("*.claim"))                  # no claim left behind


def test_an_entry_written_between_the_first_look_and_the_claim_is_not_built_again(tmp_path, monkeypatch):
    # another process built the entry and let go of its claim just after this one looked and missed
    # (seen once in a fresh clone: the 3-process test above built an entry twice)
    c = DiskCache(tmp_path)
    c.get_or_build_shared("t", 1, [({"k": 0}, lambda: np.arange(3.0))], _arrays, _decode)
    real, misses = c._lookup, []

    def first_look_misses(path, key, decode):
        if not misses:
            misses.append(path)
            return False, None
        return real(path, key, decode)

    monkeypatch.setattr(c, "_lookup", first_look_misses)
    built = []
    (v,) = c.get_or_build_shared("t", 1, [({"k": 0}, lambda: built.append(1) or np.arange(3.0))], _arrays, _decode)
    np.testing.assert_array_equal(v, np.arange(3.0))
    assert misses and built == []
    assert not list(tmp_path.rglob("*.claim"))


def test_a_claim_of_a_dead_process_or_a_stale_claim_is_broken(tmp_path):
    import os
    import socket
    import time

    from arcnav.cache import content_key

    c = DiskCache(tmp_path)
    # a claim left by a process that died (a pid that is not running on this host)
    dead = mp.get_context("fork").Process(target=lambda: None)
    dead.start()
    dead.join()
    claim = c.path_of("t", content_key("t", 1, {"k": 0})).with_suffix(".claim")
    claim.parent.mkdir(parents=True)
    claim.write_text(f"{socket.gethostname()} {dead.pid} {time.time()}\n")
    t0 = time.monotonic()
    (v,) = c.get_or_build_shared("t", 1, [({"k": 0}, lambda: np.arange(3.0))], _arrays, _decode)
    np.testing.assert_array_equal(v, np.arange(3.0))
    assert time.monotonic() - t0 < 5.0 and c.misses == 1 and not claim.exists()
    # a claim of a live process on another host that never finishes: broken once it is stale_s old
    claim2 = c.path_of("t", content_key("t", 1, {"k": 1})).with_suffix(".claim")
    claim2.parent.mkdir(parents=True, exist_ok=True)
    claim2.write_text(f"another-host {os.getpid()} {time.time()}\n")
    t0 = time.monotonic()
    (v,) = c.get_or_build_shared("t", 1, [({"k": 1}, lambda: np.arange(2.0))], _arrays, _decode, stale_s=0.3)
    np.testing.assert_array_equal(v, np.arange(2.0))
    assert 0.25 <= time.monotonic() - t0 < 5.0


def test_a_build_that_fails_releases_its_claim(tmp_path):
    c = DiskCache(tmp_path)

    def boom():
        raise RuntimeError("no")

    with pytest.raises(RuntimeError):
        c.get_or_build_shared("t", 1, [({"k": 0}, boom)], _arrays, _decode)
    assert not list(tmp_path.rglob("*.claim"))
    (v,) = c.get_or_build_shared("t", 1, [({"k": 0}, lambda: np.ones(2))], _arrays, _decode)
    np.testing.assert_array_equal(v, np.ones(2))


def test_shared_footprints_equal_the_footprints_built_here(tmp_path):
    import shapely
    from planning_fixtures import open_map, small_library

    from arcnav.planning.problem import PlannerOptions, PlanningContext

    lib = small_library()
    here = PlanningContext(open_map(), lib, PlannerOptions(), "small", disk_cache=None).prep.footprints
    cache = DiskCache(tmp_path)
    built = PlanningContext(open_map(), lib, PlannerOptions(), "small", disk_cache=cache).prep.footprints
    assert cache.misses == len(here) + 1        # one entry per footprint, and the preparation
    (tmp_path / "planner-prep").rename(tmp_path / "old")   # the preparation again, from the footprint entries
    again = PlanningContext(open_map(), lib, PlannerOptions(), "small", disk_cache=cache).prep.footprints
    assert cache.hits == len(here)
    for a, b, c in zip(here, built, again, strict=True):
        assert shapely.equals_exact(a, b, 0.0) and shapely.equals_exact(a, c, 0.0)


def test_the_preparation_entry_holds_the_run_grids_whichever_command_wrote_first(tmp_path):
    from dataclasses import replace

    from planning_fixtures import open_map, small_library

    from arcnav.planning.problem import PlannerOptions, PlanningContext

    lib = small_library()
    cache = DiskCache(tmp_path)
    plain = PlanningContext(open_map(), lib, replace(PlannerOptions(), smooth=False), "small", disk_cache=cache)
    assert not plain.prep.run_ends                       # written first, without the run grids
    smooth = PlanningContext(open_map(), lib, PlannerOptions(), "small", disk_cache=cache)
    assert smooth.prep.run_ends                          # its own entry, not the one without them
    again = PlanningContext(open_map(), lib, PlannerOptions(), "small", disk_cache=cache)
    hits = cache.hits
    assert set(again.prep.run_ends) == set(smooth.prep.run_ends) and cache.hits == hits + 1
