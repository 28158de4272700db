"""An executor for work whose result is moot once the process stops: planning off the loop.

zenoh-python has no asyncio API and planning takes seconds, so the shells run long calls in an
executor (DESIGN.md section 1). A :class:`concurrent.futures.ThreadPoolExecutor` holds the
process at exit until its running call returns (the interpreter joins its threads), so a
component told to stop while it plans would stop only when the plan is done. A
:class:`DaemonExecutor` runs calls on daemon threads and never waits for them: shutting it down
cancels what has not started and returns at once; a call still running is abandoned, and the
interpreter ends its thread when the process exits.

It is a :class:`~concurrent.futures.ThreadPoolExecutor` only so that asyncio takes it as a
loop's default executor (``loop.set_default_executor`` insists on one); it shares none of that
class's machinery, whose threads the interpreter joins.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

_STOP = None


class DaemonExecutor(ThreadPoolExecutor):
    """Up to ``max_workers`` daemon threads running submitted calls in order of submission.

    Parameters
    ----------
    max_workers : int
        Threads started, one at a time as calls find none idle.
    thread_name_prefix : str
        Threads are named ``<prefix>_<k>``.

    Notes
    -----
    ``shutdown`` never waits, whatever its ``wait`` argument (``asyncio.run`` shuts its
    default executor down with ``wait=True``): calls not yet started are cancelled, a running
    one is abandoned.
    """

    def __init__(self, max_workers: int = 1, thread_name_prefix: str = "worker") -> None:
        if max_workers < 1:
            raise ValueError(f"max_workers must be >= 1, got {max_workers}")
        super().__init__(max_workers, thread_name_prefix)   # its attributes; no thread starts
        self._limit = max_workers
        self._prefix = thread_name_prefix
        self._calls: queue.SimpleQueue = queue.SimpleQueue()
        self._daemons: list[threading.Thread] = []
        self._free = threading.Semaphore(0)
        self._lock = threading.Lock()
        self._closed = False

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        """Schedule ``fn(*args, **kwargs)``.

        Parameters
        ----------
        fn : callable
            What to run on a worker thread.
        *args, **kwargs
            Its arguments.

        Returns
        -------
        concurrent.futures.Future
            Its result or exception, once it has run.

        Raises
        ------
        RuntimeError
            After :meth:`shutdown`.
        """
        with self._lock:
            if self._closed:
                raise RuntimeError("cannot schedule new futures after shutdown")
            future: Future = Future()
            self._calls.put((future, fn, args, kwargs))
            if not self._free.acquire(blocking=False) and len(self._daemons) < self._limit:
                thread = threading.Thread(target=self._serve, daemon=True,
                                          name=f"{self._prefix}_{len(self._daemons)}")
                thread.start()
                self._daemons.append(thread)
            return future

    def _serve(self) -> None:
        while True:
            item = self._calls.get()
            if item is _STOP:
                self._calls.put(_STOP)      # and the next thread stops too
                return
            future, fn, args, kwargs = item
            del item
            if not future.set_running_or_notify_cancel():
                self._free.release()
                continue
            try:
                result = fn(*args, **kwargs)
            except BaseException as exc:  # the caller gets it from the future
                self._free.release()      # idle before the caller hears: it may submit again
                future.set_exception(exc)
                del exc
            else:
                self._free.release()
                future.set_result(result)
                del result
            del future, fn, args, kwargs

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = True) -> None:
        """Take no more calls and cancel those not started; return without waiting.

        Parameters
        ----------
        wait : bool
            Ignored: a running call is abandoned (see the class notes).
        cancel_futures : bool
            Ignored: calls not started are always cancelled.
        """
        with self._lock:
            self._closed = True
            while True:
                try:
                    item = self._calls.get_nowait()
                except queue.Empty:
                    break
                if item is not _STOP:
                    item[0].cancel()
            self._calls.put(_STOP)

    @property
    def threads(self) -> tuple[threading.Thread, ...]:
        """The threads started so far."""
        return tuple(self._daemons)
