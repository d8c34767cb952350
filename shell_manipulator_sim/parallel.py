"""Independent cases beyond one process: a map function over Dask (`--dask ADDRESS`).

    with case_mapper(args.dask, args.dask_workers, progress=bar.update) as mapper:
        results = mapper(run_case, cases)            # a list, in the order of `cases`

`address` None: the builtin map in this process (the serial run). "local": a LocalCluster of worker
processes on this machine (one thread each, bound to 127.0.0.1, no dashboard), closed afterwards. Anything
else: the address of a running scheduler (tcp://host:8786, or a scheduler file path ending in .json).

The mapped functions are the module-level, picklable `studies.parameter_studies.run_case` and `identify.fit.run_fit`;
each task's result is exactly what the serial run computes (same code, same inputs). Workers are separate
Python processes: they import the package and load the numba kernels from the on-disk cache (cache=True)
that the first compilation wrote, so only a cold cache compiles in every worker.

A scheduler that cannot be reached is a UserError (one line, exit code 2); an exception in a task (a bad
case, a diverging simulation) reaches the caller as itself.
"""
from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from .errors import UserError, one_line

LOCAL = "local"
CONNECT_TIMEOUT_S = 10.0


def add_dask_options(parser) -> None:
    """--dask [ADDRESS] and --dask-workers N of the commands that map over independent cases."""
    parser.add_argument("--dask", nargs="?", const=LOCAL, default=None, metavar="ADDRESS",
                        help="run the independent cases on Dask: 'local' (the default with a bare --dask) starts "
                             "worker processes on this machine; otherwise the address of a running scheduler "
                             "(tcp://host:8786) or its scheduler file (.json)")
    parser.add_argument("--dask-workers", type=int, default=None, metavar="N",
                        help="worker processes of --dask local (default: the number of CPUs)")


def serial_map(function: Callable, items: Iterable, progress: Callable[[int], Any] | None = None) -> list:
    out = []
    for item in items:
        out.append(function(item))
        if progress is not None:
            progress(1)
    return out


def _quiet_dask_logs() -> None:
    # connection retries and shutdown chatter go to stderr through these loggers; our error is the one line
    for name in ("distributed", "distributed.client", "distributed.comm", "distributed.core",
                 "distributed.scheduler", "distributed.worker", "distributed.nanny", "tornado"):
        logging.getLogger(name).setLevel(logging.CRITICAL)


def _start_local(workers: int | None):
    from distributed import LocalCluster

    n = workers if workers is not None else (os.cpu_count() or 1)
    if n < 1:
        raise UserError(f"--dask-workers: must be >= 1, got {n}")
    return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                        dashboard_address=None, silence_logs=logging.CRITICAL)


def _connect(address: str, cluster):
    from distributed import Client

    try:
        if cluster is not None:
            return Client(cluster, timeout=CONNECT_TIMEOUT_S)
        if address.endswith(".json"):
            if not os.path.isfile(address):
                raise UserError(f"--dask {address}: no such scheduler file")
            return Client(scheduler_file=address, timeout=CONNECT_TIMEOUT_S)
        return Client(address, timeout=CONNECT_TIMEOUT_S)
    except UserError:
        raise
    except Exception as exc:  # OSError / TimeoutError / ValueError (bad address), depending on how it fails
        raise UserError(f"--dask {address}: cannot connect to a Dask scheduler "
                        f"({exc.__class__.__name__}: {one_line(exc)})") from None


@contextlib.contextmanager
def case_mapper(address: str | None, workers: int | None = None,
                progress: Callable[[int], Any] | None = None) -> Iterator[Callable[[Callable, Iterable], list]]:
    """A map function `(function, items) -> list of results in item order`, serial or on Dask.

    `progress(1)` is called as each task completes (in completion order)."""
    if address is None:
        if workers is not None:
            raise UserError("--dask-workers: only with --dask")
        yield lambda function, items: serial_map(function, items, progress)
        return
    if workers is not None and address != LOCAL:
        raise UserError(f"--dask-workers: only with --dask {LOCAL} (a running scheduler has its own workers)")
    _quiet_dask_logs()
    cluster = None
    client = None
    try:
        if address == LOCAL:
            try:
                cluster = _start_local(workers)
            except UserError:
                raise
            except Exception as exc:
                raise UserError(f"--dask {LOCAL}: cannot start local worker processes "
                                f"({exc.__class__.__name__}: {one_line(exc)})") from None
        client = _connect(address, cluster)

        def dask_map(function: Callable, items: Iterable) -> list:
            from distributed import as_completed

            futures = client.map(function, list(items), pure=False)
            try:
                if progress is not None:
                    for future in as_completed(futures):
                        if future.status == "error":
                            break           # gather re-raises the task's own exception
                        progress(1)
                return client.gather(futures)
            finally:
                client.cancel(futures)

        yield dask_map
    finally:
        with contextlib.suppress(Exception):
            if client is not None:
                client.close()
        with contextlib.suppress(Exception):
            if cluster is not None:
                cluster.close()
