"""The Dask workers of ``--workers N`` compute single-threaded (issue 13): numba's thread count is read when
numba is imported, which a spawned worker does -- importing the parent's ``__main__``, which for
``meshseq edit`` imports meshseq -- before Dask applies ``env=``; the variables must be in the environment
the worker process starts with.  So the check runs a script whose main module imports meshseq first."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("distributed")

SCRIPT = """
import json, os
from meshseq.spacetime.distributed import WORKER_ENV, client_for, worker_threads  # numba imported here

if __name__ == "__main__":
    before = {k: os.environ.get(k) for k in WORKER_ENV}
    client, cluster = client_for(1)
    try:
        after = {k: os.environ.get(k) for k in WORKER_ENV}
        ext = client.run_on_scheduler(lambda dask_scheduler: list(dask_scheduler.extensions))
        prof = client.run(lambda: __import__("dask").config.get("distributed.worker.profile.enabled"))
        print(json.dumps({"workers": list(client.run(worker_threads).values()), "restored": before == after,
                          "stealing": "stealing" in ext, "profiler": list(prof.values())}))
    finally:
        client.close()
        cluster.close()
"""


def test_local_cluster_workers_run_one_numba_thread_and_no_stealing(tmp_path):
    script = tmp_path / "main_imports_meshseq.py"
    script.write_text(SCRIPT)
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS")}
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["restored"]  # the client's own environment is put back after the workers started
    assert not out["stealing"]  # a chunk's finishing task stays where its reconstruction is
    assert out["profiler"] == [False]  # no sampling thread beside the single-threaded solve
    (w,) = out["workers"]
    assert w["env"]["NUMBA_NUM_THREADS"] == "1"
    if (os.cpu_count() or 1) >= 2:  # with env= alone numba kept one thread per core
        assert w["numba"] == 1, w
