"""How the batch's workers are started: the fork server first, and a lean Dask cluster.

The speed these settings buy is measured by benchmarks/bench_batch.py; these tests check
that the settings are in force.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import vag_batch_jobs as jobs


def test_the_fork_server_can_start_before_the_scientific_stack_is_imported():
    # vag batch starts the server first thing, so that its 1.5-2 s of imports overlap the
    # caller's; that only helps if getting to it imports nothing heavy.
    code = ("import sys, vag.batch, vag.batch.executors as ex; import vag.cli.batch; "
            "started = ex.start_fork_server(report=False); "
            "print(started, sorted(m for m in ('numpy', 'scipy', 'pandas', 'h5py', "
            "'matplotlib', 'pydantic', 'distributed') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert res.stdout.split(maxsplit=1) == ["True", "[]\n"]


_DASK_PROBE = """
import json, os, sys
from multiprocessing import forkserver
sys.path.insert(0, sys.argv[1])
import vag_batch_jobs as jobs
from vag.batch import Workers

def main():
    before = dict(os.environ)
    workers = Workers("dask", jobs=1, scheduler=None, dask_workers=1, report=False)
    try:
        settings = workers.open().submit(jobs.dask_worker_settings).result(timeout=60)
        with open(f"/proc/{forkserver._forkserver._forkserver_pid}/environ", "rb") as fh:
            server = dict(i.decode().split("=", 1) for i in fh.read().split(b"\\0") if b"=" in i)
    finally:
        workers.close()
    print(json.dumps({"settings": settings,
                      "server_malloc_trim": server.get("MALLOC_TRIM_THRESHOLD_"),
                      "caller_malloc_trim": before.get("MALLOC_TRIM_THRESHOLD_"),
                      "environ_restored": dict(os.environ) == before}))

if __name__ == "__main__":
    main()
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_local_dask_workers_have_no_profiler_and_the_callers_malloc_settings(tmp_path):
    pytest.importorskip("distributed")
    # A fresh process, so that the Dask path itself starts the fork server.
    script = tmp_path / "probe.py"
    script.write_text(_DASK_PROBE)
    env = {k: v for k, v in os.environ.items() if k != "MALLOC_TRIM_THRESHOLD_"}
    res = subprocess.run([sys.executable, str(script), str(Path(jobs.__file__).parent)],
                         capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    probe = json.loads(res.stdout.splitlines()[-1])
    assert probe["settings"] == {"profile_enabled": False, "profiling": False,
                                 "pipeline_loaded": True}
    # The workers are forked from the server, whose C library read its malloc settings
    # when it started: from the caller's environment, not from Dask's pre-spawn one
    # (MALLOC_TRIM_THRESHOLD_=65536, which slowed every session).
    assert probe["server_malloc_trim"] is None and probe["caller_malloc_trim"] is None
    # The Nanny's pre-spawn variables (OMP_NUM_THREADS=1, ...) do not stay behind.
    assert probe["environ_restored"]


def _ignore_sigint_then_hold(ignore_s: float, ready) -> None:
    """A worker that ignores SIGINT (idle) for `ignore_s`, then holds a 'session' that only
    SIGINT ends; forever when `ignore_s` is infinite. `ready` is set once SIGINT is
    ignored: a SIGINT sent before that (the child still in multiprocessing's start-up)
    would end it with a KeyboardInterrupt, which is not the case under test."""
    import signal
    import time

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    ready.set()
    end = time.monotonic() + ignore_s
    while time.monotonic() < end:
        time.sleep(0.01)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        while True:
            time.sleep(0.01)
    except KeyboardInterrupt:
        raise SystemExit(7) from None


def test_a_cancelled_pool_interrupts_a_worker_until_it_stops_and_kills_the_deaf(monkeypatch):
    """The race of a `kill -INT` of the batch: a worker that ignored the first SIGINT (it
    was idle) and then took a session is interrupted again, so it does not outlive the
    batch; one that never listens is killed after the grace period."""
    import multiprocessing
    import signal

    from vag.batch import executors

    context = multiprocessing.get_context("fork")
    late_ready, deaf_ready = context.Event(), context.Event()
    late = context.Process(target=_ignore_sigint_then_hold, args=(0.3, late_ready))
    deaf = context.Process(target=_ignore_sigint_then_hold, args=(float("inf"), deaf_ready))
    late.start()
    deaf.start()
    # Both idle and deaf to SIGINT first (on a busy machine a child can take longer than
    # its parent to get there; CI once sent the SIGINT into the deaf one's start-up).
    assert late_ready.wait(30) and deaf_ready.wait(30)
    monkeypatch.setattr(executors, "STOP_GRACE_S", 2.0)
    executors._interrupt([late, deaf])  # the first SIGINT: both ignore it
    executors._stop_workers([late, deaf])
    late.join(5)
    deaf.join(5)
    assert late.exitcode == 7  # ended by a later SIGINT, in its handler
    assert deaf.exitcode == -signal.SIGKILL
