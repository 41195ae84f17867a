"""Where a sweep's cells run: in this process, in spawned processes, or on a Dask cluster.

Each executor takes a picklable function ``work`` and tasks that carry their ``index``, and
yields ``(index, work(task))`` as each task finishes, in any order. Interrupting the
iteration (``close()``, an exception, Ctrl-C) stops the workers at once: busy processes are
terminated, Dask futures cancelled. :mod:`utpp.study.sweep` plans the cells and stores their
results; it chooses one of these to compute them.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import socket
import time
from collections.abc import Callable, Generator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

from utpp.errors import ConfigError, one_line

__all__ = [
    "DASK_CONNECT_TIMEOUT",
    "DaskBackend",
    "Results",
    "Task",
    "connect",
    "in_process",
    "in_processes",
]

DASK_CONNECT_TIMEOUT = 5.0
"""Seconds to wait for a Dask scheduler to answer before the address is refused."""

R = TypeVar("R")

Results = Generator[tuple[int, R], None, None]
"""``(task index, result)`` pairs, as the tasks finish."""


class Task(Protocol):
    """What an executor needs of a task: its index (a picklable object otherwise)."""

    @property
    def index(self) -> int: ...


T = TypeVar("T", bound=Task)


def in_process(work: Callable[[T], R], tasks: Sequence[T]) -> Results[R]:
    """Run the tasks one after the other in this process."""
    for task in tasks:
        yield task.index, work(task)


def _ignore_sigint() -> None:
    """Worker initializer: Ctrl-C (sent to the whole process group) is the parent's to
    handle; it stops the workers itself, so they print no traceback of their own."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def in_processes(work: Callable[[T], R], tasks: Sequence[T], workers: int) -> Results[R]:
    """Run the tasks on at most ``workers`` spawned processes (no fork of a threaded parent)."""
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(tasks)), mp_context=context, initializer=_ignore_sigint
    )
    try:
        futures = {pool.submit(work, task): task.index for task in tasks}
        for future in as_completed(futures):
            yield futures[future], future.result()
    except BaseException:
        # Stop at once: terminate the busy workers rather than wait for their tasks.
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        for process in processes:
            process.join(timeout=5)
        raise
    pool.shutdown(wait=True)


def _import_dask() -> Any:
    try:
        import dask.distributed as distributed  # optional: pip install 'utpp[dask]'
    except ImportError:
        raise ConfigError(
            "--dask needs dask.distributed, which is not installed: "
            "pip install 'utpp[dask]' (or 'dask[distributed]')"
        ) from None
    return distributed


@dataclass
class DaskBackend:
    """A Dask cluster to run tasks on: ``"local"`` (a LocalCluster of ``workers`` processes
    of one thread each) or a scheduler's address. :meth:`start` connects (a bad address is
    refused before anything is written), :meth:`run` computes, :meth:`close` disconnects."""

    address: str
    workers: int
    client: Any = None
    cluster: Any = None

    def start(self) -> None:
        """Start the local cluster or connect to the scheduler (:func:`connect`)."""
        distributed = _import_dask()
        if self.address == "local":
            self.cluster = distributed.LocalCluster(
                n_workers=self.workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            )
            self.client = distributed.Client(self.cluster)
        else:
            self.client = connect(distributed, self.address, DASK_CONNECT_TIMEOUT)

    def run(self, work: Callable[[T], R], tasks: Sequence[T]) -> Results[R]:
        """Submit every task (under keys unique to this run) and yield them as they finish."""
        distributed = _import_dask()
        token = f"{os.getpid()}-{time.time_ns()}"
        futures = [
            self.client.submit(work, task, key=f"utpp-sweep-{token}-{task.index}", pure=False)
            for task in tasks
        ]
        index = {f.key: t.index for f, t in zip(futures, tasks, strict=True)}
        try:
            for future in distributed.as_completed(futures):
                yield index[future.key], future.result()
        finally:
            self.client.cancel(futures)

    def close(self) -> None:
        """Disconnect, and stop the local cluster if this backend started one."""
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def connect(distributed: Any, address: str, timeout: float) -> Any:
    """A Client of the scheduler at ``address``, or ConfigError in one line.

    A TCP address is probed with a plain connection first, so an address where nothing
    listens fails at once; anything else that does not answer as a scheduler within
    ``timeout`` seconds (another server, a firewall) fails after it.
    """

    def fail(why: str) -> ConfigError:
        return ConfigError(f"--dask {address}: {why}")

    try:
        scheme, location = distributed.comm.parse_address(address)
        distributed.comm.registry.get_backend(scheme)  # a known scheme
        if scheme == "tcp":
            host, port = distributed.comm.parse_host_port(location)
    except (ValueError, TypeError) as exc:
        raise fail(f"not a scheduler address ({one_line(exc)})") from None
    if scheme == "tcp":
        try:
            socket.create_connection((host, port), timeout=timeout).close()
        except OSError as exc:
            raise fail(f"no scheduler there ({one_line(exc)})") from None
    try:
        return distributed.Client(address, timeout=f"{timeout}s")
    except Exception as exc:  # a server that is not a scheduler fails in many ways
        why = "its reply is not Dask's protocol" if isinstance(exc, MemoryError) else exc
        raise fail(f"not a Dask scheduler, or not answering ({one_line(why)})") from None
