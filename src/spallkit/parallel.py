"""Dask for sweeps and fleets: start a LocalCluster or reach a running scheduler, check its
workers, run a batch of tasks, and shut down what was started.

dask.distributed is imported only here and only when a batch connects, so validating a
sweep file or a fleet manifest, or reading results, does not pay for it. Every problem
with the cluster is a :class:`ParallelError`, which each application words as its own.
"""

from __future__ import annotations

import asyncio
import contextlib
import importlib.util
import json
import logging
import os
import signal
import uuid
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import SpallkitError


class ParallelError(SpallkitError):
    """The Dask cluster cannot be started or reached, or its workers cannot be used."""


@dataclass(frozen=True)
class Connection:
    """A connected ``distributed.Client`` and the dashboard address worth showing, if any."""

    client: Any
    dashboard: str | None


@contextlib.contextmanager
def connect(scheduler: str | None, workers: int | None) -> Iterator[Connection]:
    """Connect to Dask for the length of a ``with`` block.

    Parameters
    ----------
    scheduler : str or None
        None: start a ``LocalCluster`` of ``workers`` processes (default one per core), one
        thread each, and close it on exit. An address (``tcp://host:8786``) or a scheduler
        file (``*.json``, as written by ``dask scheduler --scheduler-file``): use that
        cluster, whose workers must run this spallkit version.
    workers : int or None
        With a ``scheduler``, wait until this many workers are connected.

    Raises
    ------
    ParallelError
        The scheduler cannot be reached, or its workers lack spallkit or run another
        version of it.
    """
    client, cluster = _open(scheduler, workers)
    pids: list[int] = []
    try:
        if cluster is not None:
            pids = _worker_pids(client)
            _hold_sigint(False)  # a Ctrl-C held while the local workers started acts here
        # without bokeh a local dashboard page only says "install bokeh": do not advertise it
        dashboard = _dashboard(client) if cluster is None or _has_bokeh() else None
        yield Connection(client, dashboard)
    except KeyboardInterrupt:
        # Ctrl-C: end at once and quietly. The local workers' chunks in flight are lost
        # anyway (every chunk on disk is whole), so they are stopped, not waited for.
        _quiet()
        for pid in pids:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
        raise
    finally:
        if cluster is not None:
            _hold_sigint(False)  # (where the workers' pids could not be read)
        with contextlib.suppress(Exception):
            client.close(timeout=5)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=5)


def run_tasks(client, fn: Callable, tasks: Iterable[tuple[str, Any]], *,
              on_result: Callable[[str, Any], Any],
              on_error: Callable[[str, BaseException], Any], prefix: str,
              retries: int = 0) -> None:
    """Run ``fn(task)`` for each ``(name, task)`` on the cluster, one Dask task each.

    ``on_result(name, result)`` is called on the client as each task finishes (completion
    order), ``on_error(name, exception)`` for a task that raised or took down its worker
    every time it ran (``KilledWorker``: the scheduler reruns a task whose worker died,
    ``distributed.scheduler.allowed-failures`` times). Tasks not yet finished are
    cancelled on the way out, so an exception in a callback or Ctrl-C stops the batch.
    """
    from dask.distributed import as_completed

    token = uuid.uuid4().hex[:8]  # fresh keys: never collide with a cancelled earlier run
    futures = {client.submit(fn, task, key=f"{prefix}-{token}-{name}", retries=retries,
                             pure=False): name for name, task in tasks}
    try:
        # with_results: results are gathered on the client's event loop, which also copes
        # with a worker that dies after finishing a task (the task is rerun elsewhere).
        for future, result in as_completed(list(futures), loop=client.loop,
                                           with_results=True, raise_errors=False):
            if isinstance(result, BaseException):
                on_error(futures[future], result)
                continue
            future.release()  # free worker memory: the caller keeps the result
            on_result(futures[future], result)
    except KeyboardInterrupt:
        # quiet before the cancellation below: its closing comms are logged otherwise
        _quiet()
        raise
    finally:
        client.cancel([f for f in futures if not f.done()])


def _worker_pids(client) -> list[int]:
    """Process ids of the local workers (ours: started by this process)."""
    try:
        return [int(p) for p in client.run(os.getpid).values()]
    except Exception:  # noqa: BLE001 - only used to stop them on Ctrl-C
        return []


def _quiet() -> None:
    """Silence distributed's shutdown chatter (warnings about cancelled tasks and workers
    stopped) after an interrupt: the command line prints its own one line.

    distributed's logging configuration gives some child loggers levels of their own
    (``tornado.application: error``), which a parent's level does not override: every
    logger under these names is silenced."""
    roots = ("distributed", "tornado", "asyncio")
    names = [n for n in list(logging.root.manager.loggerDict) if n.split(".")[0] in roots]
    for name in (*roots, *names):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


class _IgnoreInterrupt:
    """Worker plugin: a local worker ignores Ctrl-C, which the terminal sends to every
    process of the foreground group; the client alone handles it (and stops the workers).
    Also covers workers that a nanny restarts later."""

    name = "spallkit-ignore-sigint"

    def setup(self, worker) -> None:
        with contextlib.suppress(ValueError):  # not the worker's main thread
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        # a task cancelled while it runs (the client stopped) is logged as a warning: noise
        logging.getLogger("distributed.worker.state_machine").setLevel(logging.ERROR)


def check_workers(scheduler: str | None, workers: int | None) -> None:
    """Refuse, before any work, more local workers than :data:`WORKERS_PER_CORE` per core
    (a remote ``scheduler``'s workers are not this machine's: any number may be awaited).

    Raises
    ------
    ParallelError
        One line with the limit on this machine.
    """
    cores = _cpu_count()
    if scheduler is None and workers is not None and workers > WORKERS_PER_CORE * cores:
        raise ParallelError(f"--workers {workers}: at most {WORKERS_PER_CORE * cores} local "
                            f"workers ({WORKERS_PER_CORE} per core, {cores} cores here); each "
                            "is a process computing on one core, so more only wait")


def _hold_sigint(hold: bool) -> None:
    """Block (``hold``) or unblock SIGINT in this thread, where the platform can
    (``signal.pthread_sigmask``, POSIX); a Ctrl-C that came while it was blocked is
    delivered on unblocking."""
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_BLOCK if hold else signal.SIG_UNBLOCK,
                               {signal.SIGINT})


def _open(scheduler: str | None, workers: int | None):
    check_workers(scheduler, workers)
    from dask.distributed import Client, LocalCluster

    if scheduler is None:
        n = workers or _cpu_count()
        # processes, one thread each: the work is numpy/numba and a chunk runs serially.
        # Worker processes inherit an ignored SIGINT (not a Python handler), so Ctrl-C
        # never reaches them. Here it is blocked as well while they start (a second or
        # two), not lost: a blocked signal stays pending even while ignored (POSIX leaves
        # it open, Linux keeps it), and `connect` unblocks it inside its clean-up.
        _hold_sigint(True)
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.ERROR)
            client = Client(cluster, set_as_default=False)
            with contextlib.suppress(Exception):
                client.register_plugin(_plugin())
        except BaseException:
            signal.signal(signal.SIGINT, old)
            _hold_sigint(False)
            raise
        signal.signal(signal.SIGINT, old)
        return client, cluster
    address = _address(scheduler)
    try:
        # Probe first: a Client that fails in its constructor hangs the interpreter's exit
        # for a minute trying to close itself.
        asyncio.run(_probe(address))
    except (OSError, TimeoutError, ValueError) as exc:
        raise ParallelError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    client = Client(address, timeout="30s", set_as_default=False)
    try:
        if workers:
            client.wait_for_workers(workers)
        _check_workers(client)
    except BaseException:
        client.close()
        raise
    return client, None


def _plugin():
    from dask.distributed import WorkerPlugin

    class IgnoreInterrupt(_IgnoreInterrupt, WorkerPlugin):
        pass

    return IgnoreInterrupt()


def _address(scheduler: str) -> str:
    if not scheduler.endswith(".json"):
        return scheduler
    try:  # a scheduler file, as written by `dask scheduler --scheduler-file`
        return json.loads(Path(scheduler).read_text(encoding="utf-8"))["address"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ParallelError(f"--scheduler {scheduler}: not a readable scheduler file ({exc})"
                            ) from None


async def _probe(address: str) -> None:
    from distributed.comm import connect as comm_connect

    comm = await comm_connect(address, timeout=10)
    await comm.close()


def _check_workers(client) -> None:
    """Workers of an external cluster must run the same spallkit (same numbers)."""
    from . import __version__

    def version() -> str:
        import spallkit

        return spallkit.__version__

    try:
        found = client.run(version)
    except ModuleNotFoundError:
        raise ParallelError("the Dask workers cannot import spallkit; install it on them"
                            ) from None
    other = {w: v for w, v in found.items() if v != __version__}
    if other:
        worker, v = next(iter(other.items()))
        raise ParallelError(f"worker {worker} runs spallkit {v}, this client {__version__}; "
                            "install the same version everywhere")


#: local workers allowed per core: a worker is a process computing on one thread, so more
#: than a few per core only queue for the CPU (500 on 2 cores hung for minutes, starting)
WORKERS_PER_CORE = 4


def _cpu_count() -> int:
    """Cores this process may run on (its affinity mask where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def _has_bokeh() -> bool:
    return importlib.util.find_spec("bokeh") is not None


def _dashboard(client) -> str | None:
    try:
        services = client.scheduler_info().get("services", {})
    except Exception:  # noqa: BLE001 - informational only
        return None
    return client.dashboard_link if "dashboard" in services else None
