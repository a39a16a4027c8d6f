"""Frames on Dask: a local cluster of single-threaded worker processes, or an existing cluster.

The local cluster serves no dashboard (its HTTP servers listen on a free loopback port with no
routes, so concurrent runs do not compete for 8787). Dask retries the frames of a worker that
dies; a frame's task is to render and write it, so a retried frame is simply rendered again.
"""

from __future__ import annotations

import os

from ..errors import FogvolError


def _local_cluster(n: int):
    import dask
    from distributed import Client, LocalCluster

    with dask.config.set({"distributed.scheduler.http.routes": [], "distributed.worker.http.routes": []}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0",
                               scheduler_kwargs={"dashboard": False}, silence_logs=40)
    return cluster, Client(cluster)


def _connect(scheduler: str):
    from distributed import Client

    try:
        return Client(scheduler, timeout=30)
    except Exception as exc:  # noqa: BLE001 - any failure to connect is the user's to fix
        raise FogvolError(f"cannot reach the Dask scheduler: {exc}".split("\n")[0], field="--scheduler",
                          value=scheduler) from None


def run_dask(scene_path, plan, opts, workers: int, scheduler, retries: int, done, client=None):
    try:
        from distributed import as_completed
    except ImportError:  # pragma: no cover - a declared dependency
        raise FogvolError("Dask distributed is not installed (pip install 'dask[distributed]')") from None
    from .run import render_frame

    cluster, own = None, client is None
    if client is not None:
        worker_opts = opts
    elif scheduler is None:
        cluster, client = _local_cluster(workers)
        worker_opts = opts.replace(threads=1)  # the processes are the parallelism
    else:
        client = _connect(scheduler)
        worker_opts = opts
    path = os.path.abspath(scene_path)
    todo = list(plan.todo)
    futures = []

    def submit(items, exposure):
        return [client.submit(render_frame, path, n, p, worker_opts, plan.key(n), exposure,
                              key=f"fogvol-frame-{n}-{p}-{os.getpid()}", pure=False, retries=retries)
                for n, p in items]

    try:
        if opts.preview is not None and plan.exposure is None:  # the first frame sets the exposure
            futures = submit(todo[:1], None)
            first = futures[0].result()
            plan.exposure = first.exposure
            done(first)
            todo = todo[1:]
        futures = submit(todo, plan.exposure)
        for fut in as_completed(futures):
            done(fut.result())
    except KeyboardInterrupt:
        client.cancel(futures)
        raise
    finally:
        if own:
            client.close()
        if cluster is not None:
            cluster.close()
