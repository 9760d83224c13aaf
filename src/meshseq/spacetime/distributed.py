"""The streamed edit's per-frame stage on Dask distributed (``meshseq edit --stream --workers N``).

Imported only when ``--workers`` / ``--scheduler`` is given: the default run never imports Dask.

* The :class:`~meshseq.spec.stream.ChunkSolver` (keyframe rotation logs, interpolation weights,
  which frames to reconstruct; no factorization) is sent to every worker once (``scatter(broadcast=True)``);
  each worker process factors the system the first time it needs it and keeps it.
* Dask's scheduler places the chunks; :data:`PLACE_CHUNKS` has the client place them itself instead (not
  faster in the runs measured so far).
* A task is one chunk: the worker opens the input (a zarr store, PC2 / MDD cache or OBJ sequence on a
  path every worker sees) and reads its frames itself; the scheduler carries only the task's small
  arguments, the moved handles' positions of the chunk (``chunk x k x 3`` float64) and a keyframe
  solution when the chunk holds a keyframe.
* The chunk's reconstruction stays on the worker; only its sampled distortions (``chunk`` floats) come
  back, since a frame's refinement depends on its neighbours' (:data:`.stream.LOOKAHEAD` frames).
  A second task on the same worker refines and writes the chunk into the zarr output store (whole
  chunks: workers never write the same file); for other outputs it returns the frames to the client,
  which appends them.  The client commits chunks in order (the store's ``frames``), so ``--resume``
  works as in-process.
"""

from __future__ import annotations

import os
import time

import numpy as np

from ..core.errors import UsageError
from ..streaming import open_sequence

__all__ = ["client_for", "run_chunks", "worker_threads", "WORKER_ENV"]

#: each worker process is one single-threaded solver (the machine's cores are the workers).  Set in the
#: environment the worker process *starts* with (Dask's ``pre-spawn-environ``): a spawned worker imports
#: the parent's ``__main__`` -- meshseq, numpy, numba -- before Dask's ``env=`` is applied, so with
#: ``env=`` alone numba kept 2 threads per worker (4 busy threads on 2 cores: two workers ran x0.54 of one).
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

#: ``distributed.scheduler.worker-saturation`` of our LocalCluster (Dask's default 1.1 keeps all but ~1 task
#: per worker on the scheduler); ``MESHSEQ_DASK_SATURATION`` overrides it (the benchmark compares both)
SATURATION = float(os.environ.get("MESHSEQ_DASK_SATURATION", "inf"))

#: True: the client places each chunk on the worker with the fewest in flight (:func:`run_chunks`); False (the
#: default): Dask's scheduler places them.  Measured at load ~10 (27k x 192, chunks of 16, one run each): 1 worker
#: 7.97 s, 2 workers placed by the client 8.36 s, by Dask 5.06 s; under load 18-21 the workers' busy shares were
#: 0.85 / 0.80 (client) against 0.90 / 0.87 (Dask).  Kept for the quiet re-run (``MESHSEQ_DASK_PLACE=1``)
PLACE_CHUNKS = os.environ.get("MESHSEQ_DASK_PLACE", "").strip() in ("1", "true", "yes")


def client_for(workers: int | None = None, scheduler: str | None = None):
    """``(client, cluster or None)``: a client of the cluster at ``scheduler``, or of a new ``LocalCluster``
    of ``workers`` single-threaded worker processes."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise UsageError("--workers / --scheduler need Dask distributed: pip install 'meshseq[dask]'") from None
    if scheduler:
        try:
            return Client(scheduler, timeout=30), None
        except OSError as e:
            raise UsageError(f"--scheduler: could not reach a Dask scheduler at {scheduler} ({e})") from None
    import dask

    saved = {k: os.environ.get(k) for k in WORKER_ENV}
    try:  # the nanny sets these in this process's environment to spawn the workers with them: put ours back after
        # no work stealing: a chunk's finishing task belongs where its reconstruction is (a stolen one ships
        # the chunk's input and output frames between the workers); no statistical profiler in the workers
        # (a thread sampling every 10 ms, CPU taken from the single-threaded solve)
        # and no scheduler-side queuing (``worker-saturation`` inf): each worker holds its next chunks itself,
        # so it does not wait a round trip to the scheduler -- which shares the 2 cores -- between tasks
        with dask.config.set({"distributed.nanny.pre-spawn-environ": dict(WORKER_ENV),
                              "distributed.scheduler.work-stealing": False,
                              "distributed.scheduler.worker-saturation": SATURATION,
                              "distributed.worker.profile.enabled": False}):
            cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                                   dashboard_address=os.environ.get("MESHSEQ_DASK_DASHBOARD") or None, env=dict(WORKER_ENV))
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return Client(cluster), cluster


def worker_threads() -> dict:
    """What a worker process computes with: numba's threads, the thread variables of its environment and
    its number of threads; ``client.run(worker_threads)``."""
    import numba

    return {"numba": int(numba.get_num_threads()), "env": {k: os.environ.get(k) for k in WORKER_ENV},
            "threads": len(os.listdir("/proc/self/task")) if os.path.isdir("/proc/self/task") else None}


def _opened(solver, key, open_):
    """What this worker opened for this run, kept on the run's solver (scattered once per run, so a later
    run on a long-lived cluster opens its own input and output again even at the same paths)."""
    io = solver.__dict__.setdefault("_io", {})
    if key not in io:
        io[key] = open_()
    return io[key]


def _read(solver, path, faces, a, e):
    lazy = _opened(solver, ("in", path, faces if isinstance(faces, str) else None),
                   lambda: open_sequence(path, faces=faces))
    return np.asarray(lazy.read(a, e), np.float64)


def _solve_task(solver, path, faces, a, e, W, keys):
    t, c, t_abs = time.perf_counter(), time.process_time(), time.time()
    Vs = _read(solver, path, faces, a, e)
    out, d = solver.solve(a, Vs, W, keys)
    return Vs, out, d, (time.perf_counter() - t, time.process_time() - c, os.getpid(), t_abs, time.time())


def _warm(solver, path, faces, f, W, keys):
    """Factor on this worker and load the kernels (frame ``f`` solved and refined once): the per-worker
    start, timed apart.  ``f`` must be a frame that is reconstructed, else the kernels are loaded by the
    first real task (measured: the 2-worker stage then paid every kernel load twice)."""
    t = time.perf_counter()
    Vs = _read(solver, path, faces, f, f + 1)
    out, _ = solver.solve(f, Vs, W, keys)
    if solver.refine_limit > 0:
        solver.refine(Vs, out, np.ones(1, np.int64))
    return time.perf_counter() - t


def _d_of(res):
    return res[2], res[3]


def _finish_task(solver, res, its, store, a, dtype):
    t, c, t_abs = time.perf_counter(), time.process_time(), time.time()
    Vs, out = res[0], res[1]
    if its is not None and its.any():
        solver.refine(Vs, out, its)
    if store is not None:
        def open_out():
            import zarr

            return zarr.open_group(str(store), mode="r+")["vertices"]

        # opened once per worker and run: opening the group reads its metadata (measured 4-9 ms CPU, up to
        # 280 ms of wall under load, per chunk of ~200 ms)
        _opened(solver, ("out", str(store)), open_out)[a : a + out.shape[0]] = out.astype(dtype)
        out = None
    return out, (time.perf_counter() - t, time.process_time() - c, os.getpid(), t_abs, time.time())


def run_chunks(w, solver, starts, size, T, path, faces, W, keys_of, d, counts=None, lookahead: int = 0,
               on_commit=None, progress=None, t0=None, workers=None, scheduler=None) -> dict:
    """Reconstruct, refine and write the chunks starting at ``starts`` on Dask into the writer ``w``.

    ``d (T,)`` is filled with the sampled distortions; ``counts(a, e)`` gives a chunk's refinement counts
    once the distortions up to ``lookahead`` frames past it are known (None: no refinement);
    ``on_commit(a, e, its)`` is called before the chunk ``a:e`` is committed.  Returns timings."""
    from dask.distributed import wait

    t0 = time.perf_counter() if t0 is None else t0
    tc = time.perf_counter()
    client, cluster = client_for(workers, scheduler)
    try:
        n_workers = len(client.scheduler_info()["workers"])
        startup = time.perf_counter() - tc
        store = getattr(w, "store_path", None)
        dtype = getattr(w, "dtype", np.float32)
        ts = time.perf_counter()
        sol = client.scatter(solver, broadcast=True)
        scatter_s = time.perf_counter() - ts
        tw = time.perf_counter()
        addrs = list(client.scheduler_info()["workers"])
        work = np.flatnonzero(solver.reached & ~solver.is_key)
        f = int(work[0]) if work.size else 0
        warm = client.gather([client.submit(_warm, sol, path, faces, f, W[f : f + 1], keys_of(f, f + 1), workers=[ad],
                                            allow_other_workers=False, pure=False) for ad in addrs])
        warm_s = time.perf_counter() - tw
        ts, cs, ms = time.perf_counter(), time.process_time(), time.thread_time()
        ends = [min(a + size, T) for a in starts]
        window = 2 * n_workers + 2
        # PLACE_CHUNKS: each chunk goes to the worker with the fewest solves in flight per thread, at most 2 per thread + 1
        # queued there, so that a worker starts its next solve without a round trip to the scheduler, and its
        # finishing task follows it.  Left to the scheduler, the solves are "root-ish" (a group bigger than twice
        # the threads, one scattered dependency) and Dask assigns them in runs to one worker: measured, with the
        # solving and finishing tasks in one task group (a wrapper timing them), all 24 solves of a 27k x 384
        # edit went to one of the two workers; with the groups apart, both got work (docs/scale.md).
        info = client.scheduler_info()["workers"]
        slots = {ad: max(1, int(info[ad].get("nthreads", 1))) for ad in addrs}
        in_flight = {ad: 0 for ad in addrs}
        owner = {}
        spans = []  # (pid, start, stop) of every task: each worker's busy time in the stage
        res, dfut, fin, its_of = {}, {}, {}, {}
        known = 0  # chunks (of this run) whose distortions are known, in order
        got = set()
        nxt = done = 0
        busy = np.zeros(2)  # the workers' wall and CPU seconds in the tasks
        while done < len(starts):
            while nxt < len(starts) and nxt - done < window:
                ad = min(addrs, key=lambda x: in_flight[x] / slots[x])
                if in_flight[ad] >= 2 * slots[ad] + 1:
                    break
                a, e = starts[nxt], ends[nxt]
                # loose restrictions: a chunk whose worker is gone runs elsewhere instead of waiting for it
                where = {"workers": [ad], "allow_other_workers": True} if PLACE_CHUNKS else {}
                res[nxt] = client.submit(_solve_task, sol, path, faces, a, e, W[a:e], keys_of(a, e), pure=False, **where)
                dfut[nxt] = client.submit(_d_of, res[nxt], pure=False, **where)
                in_flight[ad] += 1
                owner[nxt] = ad
                nxt += 1
            wait(list(dfut.values()) + [f for f in fin.values() if not f.done()], return_when="FIRST_COMPLETED")
            for i, f in list(dfut.items()):
                if f.done():
                    d[starts[i] : ends[i]], sec = f.result()
                    busy += sec[:2]
                    spans.append(sec[2:])
                    in_flight[owner[i]] -= 1
                    got.add(i)
                    del dfut[i]
            while known in got:
                known += 1
            reach = ends[known - 1] if known else starts[0]
            for i in range(done, nxt):
                if i in fin or i not in got:
                    continue
                if counts is not None and not (reach >= min(T, ends[i] + lookahead)):
                    continue
                its = None if counts is None else counts(starts[i], ends[i])
                # ahead of the solves already queued: a finished chunk frees its worker's memory and lets the
                # client commit in order and submit the next chunks (the window moves)
                where = {"workers": [owner[i]], "allow_other_workers": True} if PLACE_CHUNKS else {}
                fin[i] = client.submit(_finish_task, sol, res[i], its, store, starts[i], dtype, pure=False, priority=1,
                                       **where)
                its_of[i] = its
            while done in fin and fin[done].done():
                a, e = starts[done], ends[done]
                out, sec = fin.pop(done).result()
                busy += sec[:2]
                spans.append(sec[2:])
                del res[done]
                if on_commit is not None:
                    on_commit(a, e, its_of.pop(done))
                if store is None:
                    w.append(out)
                else:
                    w.commit_written(a, e)
                done += 1
                if progress is not None:
                    progress(e, T, time.perf_counter() - t0)
        stage = time.perf_counter() - ts
        client_cpu, client_loop = time.process_time() - cs, time.thread_time() - ms
        per_pid = {}
        for pid, a0, a1 in spans:
            per_pid[pid] = per_pid.get(pid, 0.0) + (a1 - a0)
        return {"workers": n_workers, "tasks": 3 * len(starts),
                # each worker process's share of the stage spent in tasks (1.0: never idle)
                "worker_busy": {str(k): round(v / stage, 3) for k, v in sorted(per_pid.items())}, "cluster_start_seconds": startup,
                "scatter_seconds": scatter_s, "warmup_seconds": warm_s, "warmup_per_worker": warm, "stage_seconds": stage,
                # this process during the stage: all its threads (with a LocalCluster, the scheduler's too) and
                # the loop above alone (submitting, reading W, committing chunks)
                "client_cpu_seconds": client_cpu, "client_loop_cpu_seconds": client_loop,
                "worker_solve_seconds": float(busy[0]), "worker_cpu_seconds": float(busy[1]),
                "worker_threads": client.run(worker_threads) if cluster is not None else None}
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
