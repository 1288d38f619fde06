"""A node run by skin_ros.run, for the runner's process tests: its behaviour is chosen by argv."""

from __future__ import annotations

import sys
import threading
import time

from skin_ros import runner
from skin_ros.parameter_spec import ParameterError
from skin_ros.runner import run, SkinNode

BEHAVIOUR = sys.argv[1]


class Subject(SkinNode):
    def __init__(self) -> None:
        if BEHAVIOUR == 'bad-config':
            raise ParameterError('parameter rate: must lie in [1, 1000] Hz, got 0')
        super().__init__('subject')
        if BEHAVIOUR == 'raise-in-callback':
            self.create_timer(0.2, lambda: 1 / 0)
        if BEHAVIOUR == 'fail':
            self.create_timer(0.2, lambda: self.fail('the device thread cannot go on'))
        if BEHAVIOUR == 'fail-from-thread':
            # A device thread's failure, with no timer or message to wake the executor.
            threading.Timer(0.3, lambda: self.fail('the device thread ended')).start()
        print('running', flush=True)

    def shutdown(self) -> None:
        if BEHAVIOUR == 'slow-shutdown':
            print('shutting down', flush=True)
            # A shutdown that takes a while (joining a device thread): signals arrive meanwhile.
            time.sleep(1.0)
        print('vented', flush=True)


if __name__ == '__main__':
    if BEHAVIOUR in ('idle-asleep', 'fail-from-thread'):
        # The executor's backstop far beyond the test's wait: only a wake-up can stop it in time.
        runner.IDLE_WAIT = 600.0
    run(Subject, 'subject')
