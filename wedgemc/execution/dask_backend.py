"""Dask backend of ``wedgemc study``: shards as ``dask.distributed`` tasks (imported lazily).

Running a study on a cluster
============================

A study with ``[execution] backend = "dask"`` (or ``wedgemc study ... --backend dask``)
sends every shard of ``batch_size`` instances to a Dask cluster as one task. Each task
samples its instances (draws depend only on the seed and the instance index, so the
result is identical to a local run), integrates and classifies them, and writes its
shard file ``instances/part-NNNNN.parquet`` *itself*, atomically. The client (the
machine where you typed ``wedgemc study``) records each finished shard in
``manifest.json``, builds the atlas at the end, and retries failed tasks (twice).

Without a scheduler address wedgemc starts a local cluster (two worker processes, one
thread each, on 127.0.0.1) — useful to check a setup. On a real cluster:

1. Install the same wedgemc (and Taichi) on every machine:
   ``pip install /path/to/wedgemc`` (it brings ``dask[distributed]``).
2. Put the study's output folder on a filesystem that every worker and the client see
   under the *same path* (NFS, Lustre, a shared volume); pass an absolute ``--output``.
   A ``sampler = "table"`` file must be visible to the workers as well.
3. Start a scheduler on one machine: ``dask-scheduler`` (it prints its address,
   e.g. ``tcp://10.0.0.5:8786``).
4. Start workers on the compute machines, one thread per process, because each
   process runs one Taichi runtime that uses every core itself:
   ``dask-worker tcp://10.0.0.5:8786 --nworkers 1 --nthreads 1``
   (for GPUs: one worker per GPU, with ``CUDA_VISIBLE_DEVICES`` set, and
   ``--arch cuda`` for the study).
5. Run the study from any machine that reaches the scheduler::

       wedgemc study studies/field_stuck_atlas.toml --backend dask \\
           --scheduler tcp://10.0.0.5:8786 --output /shared/runs/field-stuck-atlas

   If the client is interrupted, run the same command with ``--resume``: shards that
   workers finished (even those the manifest had not recorded yet) are kept.

Each worker process initialises Taichi once: the engine's runtime is process-global, is
started by the first shard the worker computes and reused by all later ones; calls into
it are serialised by a per-process lock, so a worker started with several threads is
still safe (only slower than several single-thread workers).
"""

from __future__ import annotations

import importlib
import secrets
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from wedgemc.errors import ConfigError, WedgemcError
from wedgemc.study.config import StudyConfig
from wedgemc.study.manifest import ShardRange, ShardRecord

#: Extra attempts of a failed shard task (a lost worker, a transient I/O error).
DEFAULT_RETRIES = 2

#: Workers of the local cluster started when no scheduler address is given.
LOCAL_WORKERS = 2

# Per worker process: the Taichi runtime is global to the process and not thread-safe.
_ENGINE_LOCK = threading.Lock()


def _import_dask() -> Any:
    try:
        import dask.distributed as dd
    except ImportError:
        raise ConfigError("execution.backend", "dask", "'local' unless dask.distributed is installed",
                          "Install it with: pip install 'dask[distributed]'") from None
    return dd


@contextmanager
def dask_client(address: str = "", n_workers: int = LOCAL_WORKERS) -> Iterator[Any]:
    """A client of the scheduler at ``address``, or of a fresh loopback LocalCluster."""
    dd = _import_dask()
    cluster = None
    try:
        if address:
            try:
                client = dd.Client(address, timeout="30s")
            except (OSError, TimeoutError) as error:
                raise WedgemcError(f"cannot reach the Dask scheduler at {address!r}: {error}") from None
        else:
            cluster = dd.LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                      host="127.0.0.1", dashboard_address=None)
            client = dd.Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


def shard_task(config: StudyConfig, folder: str, shard: ShardRange, engine: str, sha256: str,
               runner: str) -> ShardRecord:
    """The Dask task of one shard: compute it and write its file on the worker.

    ``runner`` names the module whose ``compute_shard`` and ``start_engine`` do the work (the
    study runner that submitted the task): resolved on the worker by name, so this backend
    does not import the layer that calls it, and a function replaced there is the one run.
    """
    module = importlib.import_module(runner)
    compute_shard, start_engine = module.compute_shard, module.start_engine
    if engine != "taichi":
        return compute_shard(config, Path(folder), shard, engine=engine, sha256=sha256)
    with _ENGINE_LOCK:
        start_engine(engine, config)  # once per worker process; a no-op afterwards
        return compute_shard(config, Path(folder), shard, engine=engine, sha256=sha256)


def run_shards_dask(config: StudyConfig, folder: Path, shards: list[ShardRange], *, engine: str, sha256: str,
                    on_result: Callable[[ShardRecord], Any], on_failure: Callable[[ShardRange, BaseException], Any],
                    stop_on_error: bool, scheduler: str | None = None, retries: int = DEFAULT_RETRIES,
                    n_workers: int = LOCAL_WORKERS, runner: str) -> None:
    """Compute ``shards`` on a Dask cluster; report each as it completes (in completion order).

    Parameters
    ----------
    config, folder, engine, sha256
        As for :func:`wedgemc.study.runner.compute_shard`; ``folder`` must be visible to
        the workers under the same path.
    runner
        Module providing ``compute_shard`` and ``start_engine`` (:func:`shard_task`).
    on_result, on_failure
        Called on the client for every finished / failed (after ``retries``) shard.
    stop_on_error
        Cancel the remaining tasks at the first failure. Tasks already running may still
        finish their file; ``--resume`` verifies and adopts it.
    scheduler
        Scheduler address; default ``execution.scheduler``; empty: a LocalCluster.
    """
    if not shards:
        return
    dd = _import_dask()
    address = config.execution.scheduler if scheduler is None else scheduler
    token = secrets.token_hex(4)  # unique keys: a long-lived scheduler must not reuse an old result
    with dask_client(address, n_workers) as client:
        futures = {client.submit(shard_task, config, str(folder), shard, engine, sha256, runner, retries=retries,
                                 pure=False, key=f"wedgemc-shard-{shard.index:05d}-{token}"): shard
                   for shard in shards}
        for future in dd.as_completed(list(futures)):
            shard = futures[future]
            try:
                result = future.result()
            except Exception as error:  # the task's own exception, or KilledWorker / cancellation
                on_failure(shard, error)
                if stop_on_error:
                    for other in futures:
                        other.cancel()
                    return
                continue
            on_result(result)


__all__ = ["DEFAULT_RETRIES", "LOCAL_WORKERS", "dask_client", "run_shards_dask", "shard_task"]
