"""One way to run many independent tasks: in this process, on local cores, or on a Dask cluster.

Sweeps (and RL runs) hand ``run_tasks`` a picklable module-level function and a list of tasks.
Each task must be a pure function of its own arguments (its seeds travel inside it), so the
results are the same whichever backend or worker count runs them; only the order in which they
arrive differs, and every result comes back with the index of its task.
"""
from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from .errors import InputError

BACKENDS = ("local", "dask", "serial")


def _indexed(fn: Callable[[Any], Any], index: int, task: Any) -> tuple[int, Any]:
    return index, fn(task)


def default_jobs() -> int:
    """The number of local workers used when none is given: every core this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _check_jobs(jobs: int | None) -> int:
    if jobs is None or jobs == -1:
        return default_jobs()
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise InputError(f"--jobs: expected a positive integer or -1 (every core), got {jobs!r}")
    return jobs


def _run_local(fn: Callable[[Any], Any], tasks: Sequence[Any], jobs: int) -> Iterator[tuple[int, Any]]:
    if jobs == 1:
        yield from _run_serial(fn, tasks)
        return
    from joblib import Parallel, delayed

    parallel = Parallel(n_jobs=jobs, backend="loky", return_as="generator_unordered", batch_size=1)
    yield from parallel(delayed(_indexed)(fn, i, task) for i, task in enumerate(tasks))


def _run_serial(fn: Callable[[Any], Any], tasks: Sequence[Any]) -> Iterator[tuple[int, Any]]:
    for i, task in enumerate(tasks):
        yield i, fn(task)


def _run_dask(fn: Callable[[Any], Any], tasks: Sequence[Any], jobs: int,
              scheduler: Any) -> Iterator[tuple[int, Any]]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise InputError("--backend dask: dask[distributed] is not installed "
                         "(pip install 'causalbench_sar[dask]')") from None
    owned: list[Any] = []
    if isinstance(scheduler, Client):
        client = scheduler
    elif scheduler:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise InputError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        owned.append(client)
    else:
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
        owned += [client, cluster]
    try:
        futures = [client.submit(_indexed, fn, i, task, pure=False) for i, task in enumerate(tasks)]
        for future in as_completed(futures):
            yield future.result()
            future.release()
    finally:
        for thing in owned:
            thing.close()


def run_tasks(fn: Callable[[Any], Any], tasks: Sequence[Any], *, backend: str = "local",
              jobs: int | None = None, scheduler: Any = None) -> Iterator[tuple[int, Any]]:
    """Run ``fn(task)`` for every task and yield ``(task_index, result)`` as each one completes.

    backend ``"serial"`` runs the tasks one by one in this process; ``"local"`` spreads them over
    ``jobs`` worker processes (joblib's loky; ``jobs=1`` is serial, ``None`` or -1 every core);
    ``"dask"`` submits them to the Dask scheduler at ``scheduler`` (an address such as
    ``tcp://host:8786``, or a ``distributed.Client``), or, with no scheduler, to a LocalCluster
    of ``jobs`` processes made for this call. ``fn`` must be picklable by reference (a
    module-level function). An exception in a task propagates out of the iterator.
    """
    if backend not in BACKENDS:
        raise InputError(f"--backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
    if scheduler is not None and backend != "dask":
        raise InputError(f"--scheduler is only for --backend dask, not {backend!r}")
    n_jobs = _check_jobs(jobs)
    tasks = list(tasks)
    if not tasks:
        return iter(())
    if backend == "serial":
        return _run_serial(fn, tasks)
    if backend == "local":
        return _run_local(fn, tasks, n_jobs)
    return _run_dask(fn, tasks, n_jobs, scheduler)
