"""Stop requests by SIGINT and SIGTERM, caught from an executable's first import on."""

from __future__ import annotations

from collections.abc import Callable
import ctypes
import os
import select
import signal
import sys
import threading
from types import FrameType

#: Set by SIGINT or SIGTERM, however often they arrive; the runner stops the node when it is set.
STOP = threading.Event()
#: Set by a supervisor (the session command, the test harness) to its pid: the node then stops
#: when that process dies, however it dies, instead of running on, unwatched, as an orphan.
PARENT_ENV = 'SKIN_PARENT_PID'
_PR_SET_PDEATHSIG = 1
#: The read end of the pipe Python's C-level signal handler writes each signal's number to
#: (signal.set_wakeup_fd), at once, even while the main thread waits in rcl: a Python handler
#: runs only when that wait returns, so without a wake-up the runner had to poll (10 Hz).
_wakeup: int | None = None


def _request_stop(signum: int, frame: FrameType | None) -> None:
    STOP.set()


def catch_stop_signals() -> threading.Event:
    """
    Turn SIGINT and SIGTERM into a request to stop (``STOP``) instead of an exception.

    An executable's entry point calls this before it imports its node: a KeyboardInterrupt
    raised while rclpy is still being imported would end the process with a traceback and no
    clean-up, and one raised later can land anywhere, a shutdown included.
    """
    global _wakeup
    signal.signal(signal.SIGINT, _request_stop)
    signal.signal(signal.SIGTERM, _request_stop)
    if _wakeup is None and threading.current_thread() is threading.main_thread():
        read, write = os.pipe2(os.O_NONBLOCK | os.O_CLOEXEC)
        signal.set_wakeup_fd(write, warn_on_full_buffer=False)
        _wakeup = read
    _stop_with_parent()
    return STOP


def on_signal(wake: Callable[[], None]) -> bool:
    """
    Call ``wake`` from a thread of its own each time a signal arrives (a runner's wake-up).

    The signal's Python handler (``_request_stop``) runs in the main thread once ``wake`` has
    ended its wait. Returns False where signals have no wake-up pipe (catch_stop_signals did not
    run in the main thread): the caller must then poll.
    """
    read = _wakeup
    if read is None:
        return False

    def watch() -> None:
        while True:
            select.select([read], [], [])
            try:
                os.read(read, 512)
            except BlockingIOError:
                continue
            try:
                wake()
            except Exception:  # the node is going away, and its wake-up with it
                return

    threading.Thread(target=watch, name='skin-signal-wake', daemon=True).start()
    return True


def _stop_with_parent() -> None:
    """Ask Linux for SIGTERM when the supervisor in PARENT_ENV dies (PR_SET_PDEATHSIG)."""
    text = os.environ.get(PARENT_ENV, '')
    if not text.isdigit() or not sys.platform.startswith('linux'):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):
        return
    supervisor = int(text)
    if os.getppid() == supervisor:
        return
    # Not its child: started through something in between (make, a shell), whose death is
    # then the signal; or reparented because the supervisor died before the request was made.
    try:
        os.kill(supervisor, 0)
    except ProcessLookupError:
        STOP.set()
    except PermissionError:
        pass  # alive, someone else's
