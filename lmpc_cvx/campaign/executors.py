"""Where the runs execute: in this process, a local process pool, or a Dask cluster.

Every executor is driven the same way (:func:`drive`): at most ``window`` runs are in flight,
each finished run is handed back at once (and written to disk by the caller), so the memory of
the submitting process is bounded by the runs in flight, not by the campaign's size. The
numerical libraries run one thread per worker (``OMP_NUM_THREADS=1`` and friends), so that
``N`` workers use ``N`` cores.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from typing import Any

from ..errors import InvalidArgumentError
from ..kernels import background
from .run import execute

#: environment variables that make BLAS/OpenMP libraries use one thread per worker
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")


#: and the one that keeps a worker's cold start in the worker (:mod:`lmpc_cvx.kernels.background`):
#: the workers already use every core
SINGLE_PROCESS = {background.SWITCH: "0"}


@contextlib.contextmanager
def single_threaded() -> Iterator[None]:
    """Set :data:`THREAD_VARIABLES` to 1 and :data:`SINGLE_PROCESS` (where unset) for the processes started now."""
    values = {**dict.fromkeys(THREAD_VARIABLES, "1"), **SINGLE_PROCESS}
    saved = {k: os.environ.get(k) for k in values}
    for k, v in values.items():
        os.environ.setdefault(k, v)
    try:
        yield
    finally:
        for k, old in saved.items():
            if old is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = old


def default_workers() -> int:
    """The number of local workers by default: the cores this process may use.

    Returns
    -------
    int
        ``len(os.sched_getaffinity(0))`` where available, else ``os.cpu_count()``.
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def drive(
    submit: Callable[[Any], Future[Any]],
    runs: Iterable[Any],
    window: int,
    on_done: Callable[[dict[str, Any]], None],
    wait_any: Callable[[set[Any]], set[Any]] | None = None,
) -> None:
    """Submit ``runs`` keeping at most ``window`` in flight; call ``on_done`` with each record.

    Parameters
    ----------
    submit : callable
        ``run -> future`` of :func:`~lmpc_cvx.campaign.run.execute`.
    runs : iterable of RunSpec
        The runs to compute.
    window : int
        The largest number of runs in flight.
    on_done : callable
        Called in this process with each finished run's record, in completion order.
    wait_any : callable, optional
        ``set of futures -> set of done futures`` (default: :func:`concurrent.futures.wait`).
    """
    pending = iter(runs)
    flight: set[Any] = set()

    def fill() -> None:
        while len(flight) < window:
            try:
                run = next(pending)
            except StopIteration:
                return
            flight.add(submit(run))

    if wait_any is None:

        def wait_any(futures: set[Any]) -> set[Any]:
            return wait(futures, return_when=FIRST_COMPLETED).done

    fill()
    try:
        while flight:
            for fut in wait_any(flight):
                flight.discard(fut)
                on_done(fut.result())
            fill()
    finally:
        for fut in flight:
            fut.cancel()


class InlineExecutor(Executor):
    """Runs each submitted call at once in this process (one worker, no start-up cost)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        """Call ``fn(*args, **kwargs)`` now; return a finished future.

        Parameters
        ----------
        fn : callable
            The function.
        *args
            Its positional arguments.
        **kwargs
            Its keyword arguments.

        Returns
        -------
        concurrent.futures.Future
            Done, with the result (or the exception).
        """
        fut: Future[Any] = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # pragma: no cover - execute() does not raise
            fut.set_exception(exc)
        return fut


def run_local(runs: list[Any], workers: int, on_done: Callable[[dict[str, Any]], None]) -> None:
    """Compute ``runs`` here (``workers = 1``) or in a pool of ``workers`` spawned processes.

    Parameters
    ----------
    runs : list of RunSpec
        The runs.
    workers : int
        The number of processes.
    on_done : callable
        Called with each finished run's record.
    """
    if workers == 1:
        ex = InlineExecutor()
        drive(lambda r: ex.submit(execute, r), runs, 1, on_done)
        return
    context = multiprocessing.get_context("spawn")
    with (
        single_threaded(),
        ProcessPoolExecutor(
            max_workers=workers, mp_context=context, initializer=watch_parent, initargs=(os.getpid(),)
        ) as pool,
        terminated_as_interrupt(),
    ):
        try:
            drive(lambda r: pool.submit(execute, r), runs, 2 * workers, on_done)
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            for process in list(getattr(pool, "_processes", {}).values()):  # the runs in flight end too
                process.terminate()
            raise


#: how often a worker looks whether the process that started it is still there [s]
PARENT_POLL_S = 0.5


def watch_parent(parent: int) -> None:
    """In a worker: end this process when ``parent`` is gone (killed, even by SIGKILL), within :data:`PARENT_POLL_S`.

    Parameters
    ----------
    parent : int
        The process id of the campaign's process.
    """
    import threading
    import time

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)  # no cleanup to wait for: the parent that would read the results is gone

    threading.Thread(target=watch, name="lmpc-parent-watch", daemon=True).start()


@contextlib.contextmanager
def terminated_as_interrupt() -> Iterator[None]:
    """Turn SIGTERM into :class:`KeyboardInterrupt` meanwhile (main thread only), so the pool is shut down."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def run_dask(runs: list[Any], scheduler: Any, workers: int | None, on_done: Callable[[dict[str, Any]], None]) -> None:
    """Compute ``runs`` on a Dask cluster.

    Parameters
    ----------
    runs : list of RunSpec
        The runs.
    scheduler : str or distributed.Client
        ``"tcp://HOST:PORT"`` of a running scheduler, ``"local"`` for a new LocalCluster of
        ``workers`` single-threaded worker processes, or a connected Client.
    workers : int or None
        Workers of a LocalCluster (default: the cores); for a remote cluster, the window of runs
        in flight is twice its number of worker threads.
    on_done : callable
        Called with each finished run's record.

    Raises
    ------
    InvalidArgumentError
        If ``dask.distributed`` is not installed or the scheduler cannot be reached.
    """
    try:
        import distributed
    except ImportError:
        raise InvalidArgumentError('a Dask scheduler needs dask.distributed: pip install "lmpc-cvx[cluster]"') from None
    stack = contextlib.ExitStack()
    with stack:
        if isinstance(scheduler, distributed.Client):
            client = scheduler
        elif scheduler == "local":
            import dask

            n = workers or default_workers()
            stack.enter_context(single_threaded())
            # the statistical profiler samples every thread each 10 ms: 60 % slower runs here
            stack.enter_context(dask.config.set({"distributed.worker.profile.enabled": False}))
            cluster = stack.enter_context(
                distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
            )
            client = stack.enter_context(distributed.Client(cluster))
        else:
            try:
                client = stack.enter_context(distributed.Client(scheduler, timeout="20s"))
            except (OSError, TimeoutError) as exc:
                raise InvalidArgumentError(f"cannot reach the Dask scheduler {scheduler!r}: {exc}") from None
        threads = sum(client.nthreads().values()) or 1
        done_queue = distributed.as_completed()

        def submit(run: Any) -> Any:
            fut = client.submit(execute, run, pure=False, key=f"lmpc-cvx-run-{run.key}")
            done_queue.add(fut)
            return fut

        def wait_any(flight: set[Any]) -> set[Any]:
            return {next(done_queue)}

        drive(submit, runs, 2 * threads, on_done, wait_any)
