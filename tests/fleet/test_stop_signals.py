"""A component that has finished by itself and is exiting is not killed by the launcher's
SIGTERM (``fleet.components.ignore_stop_signals``): once seen as exit code -15 in one of 20
back-to-back runs, the sim having logged "stopped"."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap

import pytest

# The component's end: the stop signals set as ``how`` says, then an interpreter that takes a
# second to finalise (as a Zenoh runtime or a pool's threads being torn down do).
EXITING = textwrap.dedent("""
    import os, sys, time
    from fleet import components, lifecycle
    if sys.argv[1] == "ignore":
        components.ignore_stop_signals()
    else:
        lifecycle.install()      # a Python handler, as during start-up
    class Slow:
        def __del__(self):       # the interpreter finalising: say so, and take a second
            os.write(1, b"exiting\\n")
            time.sleep(1.0)
    keep = Slow()
""")


@pytest.mark.parametrize("how, code", [("ignore", 0), ("handler", -signal.SIGTERM)])
def test_a_sigterm_while_the_interpreter_finalises(how, code):
    proc = subprocess.Popen([sys.executable, "-c", EXITING, how], stdout=subprocess.PIPE,
                            text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "exiting"
    proc.send_signal(signal.SIGTERM)    # while the Slow object's __del__ sleeps
    assert proc.wait(timeout=30) == code
