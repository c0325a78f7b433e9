"""Where points run: in this process, on a local process pool, or on a Dask cluster.

Each backend takes ``(point, machine)`` tasks and yields finished rows as they come, in any order
(rows carry their point's key and index). Points are independent and deterministic, so every
backend gives the same numbers. At most a few tasks per worker are in flight, so a sweep of
millions of points does not queue millions of futures.
"""
from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from itertools import islice

from gpusim.errors import GpusimError
from gpusim.sweep.run import failed_row, run_point

IN_FLIGHT_PER_WORKER = 4
MAX_POOL_RESTARTS = 3
PARENT_POLL_S = 0.5


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def run_serial(tasks: Iterable) -> Iterator[dict]:
    for point, machine in tasks:
        yield run_point(point, machine)


def _worker_init(sweep_pid: int) -> None:
    """Workers leave Ctrl-C to the sweep process, which stops and saves what is done, and exit
    when the sweep process is gone (a pool's workers otherwise outlive a killed parent)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch():
        while True:
            time.sleep(PARENT_POLL_S)
            try:
                os.kill(sweep_pid, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:
                pass

    threading.Thread(target=watch, name="gpusim-sweep-parent-watch", daemon=True).start()


def _pool(workers: int) -> ProcessPoolExecutor:
    methods = multiprocessing.get_all_start_methods()
    if "forkserver" in methods:  # safe with threads in the parent, and imports gpusim only once
        ctx = multiprocessing.get_context("forkserver")
        from gpusim.technique import module_names  # the registered techniques' modules

        ctx.set_forkserver_preload(["gpusim.sweep.run", *module_names()])
    else:
        ctx = multiprocessing.get_context("spawn")
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                               initargs=(os.getpid(),))


def run_pool(tasks: Iterable, workers: int) -> Iterator[dict]:
    """Rows from a pool of ``workers`` processes. A pool whose worker dies is rebuilt and the
    unfinished points resubmitted (at most ``MAX_POOL_RESTARTS`` times)."""
    queue = iter(tasks)
    pending: dict = {}
    retry: list = []
    restarts = 0
    pool = _pool(workers)
    try:
        while True:
            broken = False
            while not broken and len(pending) < workers * IN_FLIGHT_PER_WORKER:
                task = retry.pop() if retry else next(queue, None)
                if task is None:
                    break
                try:
                    pending[pool.submit(run_point, *task)] = task
                except BrokenProcessPool:
                    retry.append(task)
                    broken = True
            if not pending and not broken:
                return
            if not broken:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    task = pending.pop(fut)
                    try:
                        row = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        retry.append(task)
                        continue
                    yield row
            if broken:
                retry.extend(pending.values())
                pending.clear()
                pool.shutdown(wait=True, cancel_futures=True)
                restarts += 1
                if restarts > MAX_POOL_RESTARTS:
                    raise GpusimError(f"sweep workers died {restarts} times; {len(retry)} point(s) "
                                      "not run (rerun to resume)")
                pool = _pool(workers)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def machine_digest(machine) -> str:
    text = json.dumps(machine.resolved(), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _check_address(address: str) -> None:
    """Raise ValueError for a TCP address without a host and port, before a ``Client`` exists:
    a client built on one fails late and again as it is collected, after the error line."""
    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port

    scheme, location = parse_address(address)
    if scheme in ("tcp", "tls"):
        parse_host_port(location)


def connect(address: str, timeout_s: float):
    """A Dask client of the scheduler at ``address``, or a one-line error."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise GpusimError("--scheduler needs Dask: pip install 'gpusim[dask]'") from None
    try:
        _check_address(address)
        return Client(address, timeout=f"{timeout_s}s", set_as_default=False)
    except Exception as exc:  # OSError, TimeoutError, ValueError for a bad address...
        why = " ".join(str(exc).split()) or type(exc).__name__
        raise GpusimError(f"cannot reach the Dask scheduler at {address}: {why[:200]}") from None


def run_dask(tasks: Iterable, client) -> Iterator[dict]:
    """Rows from the Dask cluster of ``client`` (from ``connect``, made before the sweep starts
    so that an unreachable scheduler stops it before any output); the client is closed at the
    end. A task Dask gives up on (a worker killed under it twice) is a failed row with Dask's
    error."""
    from dask.distributed import as_completed

    try:
        workers = max(1, sum(client.nthreads().values()))
        queue = iter(tasks)
        futures = {}

        def submit(task):
            point, machine = task
            key = f"gpusim-point-{point.key}-{machine_digest(machine)}"  # unique on a shared cluster
            fut = client.submit(run_point, point, machine, key=key, retries=1, pure=False)
            futures[fut.key] = task
            return fut

        first = [submit(t) for t in islice(queue, workers * IN_FLIGHT_PER_WORKER)]
        stream = as_completed(first, loop=client.loop)
        for fut in stream:
            point, _ = futures.pop(fut.key)
            if fut.status == "finished":
                yield fut.result()
            else:
                try:
                    exc = fut.exception()
                except BaseException as why:  # a cancelled future raises instead
                    exc = why
                yield failed_row(point, f"{type(exc).__name__}: {exc}")
            fut.release()
            task = next(queue, None)
            if task is not None:
                stream.add(submit(task))
    finally:
        client.close()
