"""protocols.executor.DaemonExecutor: work abandoned at shutdown does not hold the process."""

from __future__ import annotations

import asyncio
import subprocess
import sys
import textwrap
import threading
import time

import pytest

from protocols.executor import DaemonExecutor


def test_calls_run_in_order_and_return_or_raise_through_their_futures():
    pool = DaemonExecutor(1, thread_name_prefix="planner")
    seen: list[int] = []
    futures = [pool.submit(lambda k=k: seen.append(k) or k * k) for k in range(5)]
    assert [f.result(timeout=5) for f in futures] == [0, 1, 4, 9, 16]
    assert seen == [0, 1, 2, 3, 4]
    with pytest.raises(ZeroDivisionError):
        pool.submit(lambda: 1 / 0).result(timeout=5)
    assert [t.name for t in pool.threads] == ["planner_0"] and pool.threads[0].daemon
    pool.shutdown()


def test_an_idle_thread_is_reused_and_no_more_than_max_workers_start():
    pool = DaemonExecutor(3)
    for _ in range(4):
        pool.submit(time.sleep, 0.0).result(timeout=5)
    assert len(pool.threads) == 1
    release = threading.Event()
    busy = [pool.submit(release.wait, 5) for _ in range(5)]
    assert len(pool.threads) == 3
    release.set()
    assert all(f.result(timeout=5) for f in busy)
    pool.shutdown()
    with pytest.raises(ValueError):
        DaemonExecutor(0)


def test_shutdown_returns_at_once_cancels_what_has_not_started_and_refuses_more():
    pool = DaemonExecutor(1)
    release = threading.Event()
    running = pool.submit(release.wait, 10)
    while not running.running():
        time.sleep(0.001)
    queued = pool.submit(time.sleep, 0.0)
    started = time.monotonic()
    pool.shutdown(wait=True)
    assert time.monotonic() - started < 0.5
    assert queued.cancelled() and running.running()
    with pytest.raises(RuntimeError):
        pool.submit(time.sleep, 0.0)
    release.set()
    assert running.result(timeout=5) is True     # the abandoned call still finishes if it can
    pool.threads[0].join(timeout=5)
    assert not pool.threads[0].is_alive()          # and its thread then stops


def test_asyncio_run_returns_while_the_default_executor_is_still_busy():
    async def main() -> None:
        loop = asyncio.get_running_loop()
        loop.set_default_executor(DaemonExecutor(2))
        loop.run_in_executor(None, time.sleep, 30.0)
        await asyncio.sleep(0.05)
    started = time.monotonic()
    asyncio.run(main())
    assert time.monotonic() - started < 5.0


def test_a_process_exits_normally_while_a_call_is_still_running():
    script = textwrap.dedent("""
        import time
        from protocols.executor import DaemonExecutor
        pool = DaemonExecutor(1)
        pool.submit(time.sleep, 60.0)
        pool.shutdown(wait=False, cancel_futures=True)
        print("done")
    """)
    started = time.monotonic()
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=30)
    assert proc.returncode == 0 and proc.stdout == "done\n", proc.stderr
    assert time.monotonic() - started < 20.0
