"""
Reliability, process faults: each node of a tracking stack SIGKILLed in turn and restarted.

One stack per backend (the sim inside the driver; the serial twin beside it) tracks a constant
curvature with ff_fb. Each node is killed, the time to the safe state is measured from the kill
(the driver's DDS source stamp of the first vented ``pressure/applied``, or the twin's own report
of its watchdog vent), the node is started again with the same command line, and control must
resume with no pressure above the commands applied just before the fault (within the
regulator's half band).

Every pressure is judged by the driver's own stamp of it (the DDS source timestamp, wall time)
against the wall time of the kill or restart, never by when the probe got to it: on a loaded
machine the probe takes the stack's messages late, and a pressure the killed driver applied before
its kill, taken by the probe after the restart, is not one the new driver applied.
"""

from __future__ import annotations

import bisect
from itertools import pairwise
import math
import re
import time

import pytest
from std_msgs.msg import Float64MultiArray

from skin_model.defaults import MAX_PRESSURE
from skin_model.units import PSI
from skin_ros.arrays import nanoseconds_of
from skin_ros.diagnostics import READY_KEY, status_values
from skin_ros.names import SegmentNames, status_name
from skin_ros.qos import OWNER_LEASE
from skin_testing.control_stack import ControlStack, Record, write_stack

pytestmark = pytest.mark.graph

ROBOT = 'rel'
SEGMENT = 'seg0'
NAMES = SegmentNames(ROBOT, SEGMENT)
#: Held for the whole test: a bend the ff_fb controller reaches well inside max_pressure.
REFERENCE = (1.5, 0.0)
#: Tracking counts as resumed when the estimate is this close to the reference, 1/m, on average
#: over the last TRACKING_WINDOW samples. Not one sample: the regulator's bang-bang band (1.47 psi
#: each side, docs/design.md §5) holds its pressure until the command leaves it, so ff_fb's
#: integral part hunts between two levels about 0.2 1/m apart at this bend (measured: truth 1.37
#: and 1.57 1/m, a few seconds each), and one noisy sample of the low level read 0.158 1/m off.
TRACKING_TOLERANCE = 0.15
TRACKING_WINDOW = 50  # samples: 0.5 s at the driver's 100 Hz
#: The window's estimates must be one unbroken stretch: no two consecutive ones further apart than
#: this (by their stamps, s), so estimates from before the estimator's kill (a restart takes
#: seconds) never count. Ten periods: a driver late on a loaded machine samples less often than
#: 100 Hz without anything having been restarted.
TRACKING_GAP = 0.1
#: The driver's defaults (docs/design.md §3) and cycle period, s.
COMMAND_TIMEOUT = 0.5
PERIOD = 0.01
#: A vent is timed by the driver's stamp of the first vented pressure/applied (or by the twin's
#: own clock), from the kill: the scheduling of a dozen processes on a loaded 2-core machine can
#: wake the driver (or the twin) late, as test_driver_graph's watchdog test allows for (s).
SCHEDULING = 0.1
#: The twin's host timeout (skin_driver device, default), s.
HOST_TIMEOUT = 0.5
#: The regulator's half band (docs/design.md §5: 10 ADC = 2.94 psi band): a difference within it is
#: one the regulator does not act on, so it is no spike.
HALF_BAND = 1.47 * PSI
#: The last safe command is the envelope of this long a stretch of tracking (s): about as long
#: as the restart and resumption it is compared with.
SAFE_WINDOW = 3.0
#: Longest time from re-established control (enable, or fresh curvature) to tracking, s: a few
#: times the 2019 Table II settling time of ff_fb, on a loaded 2-core machine.
RESUME_BOUND = 3.0
#: What the controller's claim says while a driver started again is still being discovered
#: (skin_ros.actuation.Actuation.claim).
DISCOVERING = ('no driver serves', 'did not answer')


def _seconds(stamp) -> float:
    return nanoseconds_of(stamp) * 1e-9


def _vented(values) -> bool:
    return all(p == 0.0 for p in values)


class Tracking:
    """The stack under test and what the probe saw of it."""

    def __init__(self, graph, stack: ControlStack) -> None:
        self.graph = graph
        self.stack = stack
        self.probe = graph.probe
        self.record: Record = stack.records[SEGMENT]
        #: pressure/measured and pressure/applied with the driver's own stamp of each (wall s):
        #: each is timed where it happened, not when the probe got to it.
        self.measured, self.applied = (
            self.probe.collect_stamped(Float64MultiArray, topic, 100, lambda m: list(m.data))
            for topic in (NAMES.pressure_measured, NAMES.pressure_applied))

    def process(self, role: str):
        wanted = {'driver': f'{ROBOT}_driver', 'reference': f'{ROBOT}_reference'}.get(
            role, f'{ROBOT}_{SEGMENT}_{role}')
        return next(p for p in reversed(self.graph.processes)
                    if p.name.startswith(wanted) and p.alive())

    def error(self, end: int) -> float:
        """
        Mean distance (1/m) of the TRACKING_WINDOW estimates up to index ``end`` from the
        reference.

        Infinite unless they are one unbroken stretch (TRACKING_GAP): after the estimator's
        restart, estimates from before its kill must not count.
        """
        recent = self.record.curvature[max(end + 1 - TRACKING_WINDOW, 0):end + 1]
        stamps = [_seconds(c.header.stamp) for c in recent]
        if len(recent) < TRACKING_WINDOW or any(
                b - a > TRACKING_GAP for a, b in pairwise(stamps)):
            return math.inf
        return sum(math.hypot(c.vector.x - REFERENCE[0], c.vector.y - REFERENCE[1])
                   for c in recent) / len(recent)

    def wait_tracking(self, since: float, timeout: float) -> float:
        """
        Spin until the records show the segment tracking from ``since`` (wall s) on; return
        the time from ``since`` to that (s).

        Tracking is reached at the estimator's stamp of the first estimate from ``since`` on
        that ends a tracking window while the driver applied pressure (its newest pressure
        stamped by then is not vented). By the senders' stamps, never by when the probe got to
        the messages: the probe takes each stream late by its own amount on a loaded machine.
        """
        curvature, applied = self.record.curvature, self.applied
        cursor = [bisect.bisect_left(curvature, since, key=lambda c: _seconds(c.header.stamp))]
        found: list[float] = []

        def tracking() -> bool:
            while not found and cursor[0] < len(curvature):
                index = cursor[0]
                stamp = _seconds(curvature[index].header.stamp)
                if stamp >= since and self.error(index) < TRACKING_TOLERANCE:
                    if not applied or applied[-1][0] < stamp:
                        return False  # the driver's pressures of that time are not in yet
                    last = bisect.bisect_right(applied, stamp, key=lambda a: a[0]) - 1
                    if last >= 0 and applied[last][0] >= since and \
                            not _vented(applied[last][1]):
                        found.append(stamp)
                cursor[0] += 1
            return bool(found)

        assert self.probe.spin_until(tracking, timeout), (
            f'not tracking {REFERENCE} within {timeout} s of the probe: error '
            f'{self.error(len(curvature) - 1):.3f} 1/m, applied {applied[-1:]} (the newest '
            f'{self.age():.2f} s old at the probe)')
        return found[0] - since

    def wait_applied(self, until: float, timeout: float = 30.0) -> None:
        """Spin until the probe holds the driver's pressures stamped up to ``until`` (wall s)."""
        assert self.probe.spin_until(lambda: bool(self.applied) and
                                     self.applied[-1][0] >= until, timeout), \
            f'no pressure/applied stamped after {until:.2f} (newest {self.age():.2f} s old)'

    def age(self) -> float:
        """How old the newest pressure the probe has taken is (s): how far behind it is."""
        return time.time() - self.applied[-1][0] if self.applied else math.inf

    def last_safe(self) -> float:
        """
        The highest pressure applied in the last SAFE_WINDOW s of tracking before a fault (Pa).

        ff_fb holding a constant reference still moves its command with the estimate's noise;
        a spike is a pressure above that envelope, not above one sample of it.
        """
        end = self.applied[-1][0]
        return max(max(v) for t, v in self.applied if t >= end - SAFE_WINDOW)

    def wait_vented(self, since: float, timeout: float = 3.0) -> float:
        """
        Spin until pressure/applied is vented; return the time from ``since`` (wall s) to the
        driver's stamp of the first vented one.
        """
        def vented() -> bool:
            return any(t >= since and _vented(v) for t, v in self.applied[-20:])

        assert self.probe.spin_until(vented, timeout), 'never vented'
        return next(t for t, v in self.applied if t >= since and _vented(v)) - since

    def peak_since(self, since: float) -> float:
        """The highest pressure the driver applied from ``since`` (wall s) on (Pa)."""
        return max((max(v) for t, v in self.applied if t >= since), default=0.0)

    def status(self, node: str, since: int = 0):
        """The newest status of ``node`` among /diagnostics arrays from index ``since`` on."""
        name = status_name(node, NAMES.label)
        for array in reversed(self.stack.diagnostics[since:]):
            for status in array.status:
                if status.name == name:
                    return status
        return None

    def ready(self, node: str, since: int = 0) -> bool:
        status = self.status(node, since)
        return status is not None and status_values(status).get(READY_KEY) == 'true'

    def enable(self, since: int = 0, timeout: float = 30.0) -> float:
        """
        Enable the controller once it says it is ready; return the wall time of that.

        ``since``: the index of /diagnostics from which on its statuses count (a restarted
        controller's, not those its killed predecessor sent).
        """
        assert self.probe.spin_until(lambda: self.ready('ff_fb', since), timeout), \
            f'controller never ready: {self.status("ff_fb", since)}'
        deadline = time.monotonic() + timeout
        # A driver started again is still being discovered: the controller has not matched its
        # claim service yet ('no driver serves'), or a claim sent before the service matched went
        # unanswered ('did not answer'); either way it is asked again.
        while not (response := self.stack.enable('ff_fb', SEGMENT)).success:
            assert any(s in response.message for s in DISCOVERING) and \
                time.monotonic() < deadline, response.message
            self.probe.spin_for(0.2)
        return time.time()


def start_stack(graph, tmp_path, backend: str):
    config = write_stack(tmp_path, ROBOT, [{'name': SEGMENT, 'material': 'dragon_skin_10_slow'}])
    driver: dict = {}
    twin = None
    if backend == 'serial':
        link = tmp_path / 'twin_tty'
        twin = graph.start('skin_driver', 'device', '--config', str(config), '--link', str(link),
                           '--seed', '5', name='twin')
        twin.wait_for_output('/dev/pts/')
        driver = {'backend': 'serial', 'port': str(link), 'reconnect_max': 0.2}
    stack = ControlStack(graph, config, ROBOT, [SEGMENT],
                         reference={'profile': 'steps', 'autostart': True,
                                    'points': [0.0, *REFERENCE]},
                         controllers={'ff_fb': {'mode': 'ff_fb'}}, driver=driver)
    return Tracking(graph, stack), twin


def _stale(controller) -> str:
    """The controller's own warnings of stale curvature (it vents on them), or 'nothing'."""
    said = [line for line in controller.stderr().splitlines() if 'curvature stale' in line]
    return '; '.join(said[-3:]) or 'nothing'


def twin_vents(twin) -> list[float]:
    """The twin's own reports of a watchdog vent: how long the host had been silent, s."""
    return [float(v) for v in re.findall(r'host silent for ([0-9.]+) s, vented', twin.stderr())]


@pytest.mark.parametrize('backend', ['sim', 'serial'])
def test_each_node_killed_and_restarted_during_ff_fb_tracking(graph, tmp_path, reliability,
                                                              backend):
    run, twin = start_stack(graph, tmp_path, backend)
    probe = graph.probe
    where = 'the sim' if backend == 'sim' else 'the serial twin'
    run.wait_tracking(run.enable(timeout=60.0), 20.0)

    def resumed(role: str, since: float, last_safe: float, how: str,
                interrupted: bool = True) -> None:
        took = run.wait_tracking(since, RESUME_BOUND + 10.0)
        run.wait_applied(since + took + 1.0)  # a second of tracking after resumption: its peak
        peak = run.peak_since(since)
        reliability.row('process', f'{role} restarted after SIGKILL ({where}): peak pressure '
                        'above the last safe command', how, (peak - last_safe) / PSI, 'psi',
                        HALF_BAND / PSI)
        if interrupted:
            reliability.row('process', f'{role} restarted after SIGKILL ({where}): control '
                            'resumed', f'{how}; within {TRACKING_TOLERANCE} 1/m of the '
                            'reference (mean of 0.5 s)', took, 's', RESUME_BOUND)

    # --- the controller: the driver's watchdog vents, the claim lapses ------------------------
    last_safe = run.last_safe()
    assert last_safe > 1.0 * PSI, f'the reference bends too little to see a vent: {last_safe}'
    controller = run.process('ff_fb')
    killed = time.time()
    controller.kill()
    vented = run.wait_vented(killed)
    reliability.row('process', f'SIGKILL the controller during ff_fb tracking ({where})',
                    "vented by the driver's watchdog, the claim lapsed (bound: command_timeout + "
                    'one period + 0.1 s scheduling allowance)', vented, 's',
                    COMMAND_TIMEOUT + PERIOD + SCHEDULING)
    since = len(run.stack.diagnostics)
    graph.restart(controller)
    enabled = run.enable(since)
    resumed('the controller', enabled, last_safe, 'enabled again')

    # --- the estimator: the controller finds the curvature stale and vents -------------------
    last_safe = run.last_safe()
    estimator = run.process('estimator')
    killed = time.time()
    estimator.kill()
    vented = run.wait_vented(killed)
    reliability.row('process', f'SIGKILL the estimator during ff_fb tracking ({where})',
                    'the controller found the curvature stale and vented (bound: '
                    'command_timeout + one period + 0.1 s scheduling allowance)', vented, 's',
                    COMMAND_TIMEOUT + PERIOD + SCHEDULING)
    graph.restart(estimator)

    def fresh() -> float | None:
        """The restarted estimator's stamp of its first curvature."""
        return next((_seconds(c.header.stamp) for c in run.record.curvature
                     if _seconds(c.header.stamp) > killed), None)

    assert probe.spin_until(lambda: fresh() is not None, 30.0), \
        'the restarted estimator publishes no curvature'
    resumed('the estimator', fresh(), last_safe,
            'rest geometry measured again, the controller resumed by itself')

    # --- the learner and the reference: nothing commands through them while tracking (on
    # the sim only: neither touches the driver, so the backend changes nothing for them) -----
    for role in ('learner', 'reference') if backend == 'sim' else ():
        last_safe = run.last_safe()
        process = run.process(role)
        killed = time.time()
        process.kill()
        # Longer than any vent would take, and until the driver's pressures of that time are in.
        probe.spin_for(COMMAND_TIMEOUT + 0.5)
        end = killed + COMMAND_TIMEOUT + 0.5
        assert probe.spin_until(lambda e=end: run.applied[-1][0] >= e, 10.0), \
            f'no pressure/applied after the {role} was killed'
        held = [v for t, v in run.applied if killed <= t <= end]
        assert held, f'the driver applied nothing in the {end - killed:g} s after the kill'
        vents = sum(_vented(v) for v in held)
        assert not vents, (f'{vents} of {len(held)} pressures vented after the {role} was '
                           f'killed; the controller said: {_stale(run.process("ff_fb"))}')
        # And tracking with the node still dead, within the bound a resumption has: at one
        # instant the error is the phase of the integral's hunt (TRACKING_TOLERANCE), not a fault.
        took = run.wait_tracking(end, RESUME_BOUND + 10.0)
        assert took <= RESUME_BOUND, \
            f'tracking not reached within {RESUME_BOUND} s of the {role} kill: {took:.2f} s'
        peak = max(max(v) for v in held)
        reliability.row('process', f'SIGKILL the {role} during ff_fb tracking ({where})',
                        'tracking went on: the controller keeps its model and last reference',
                        (peak - last_safe) / PSI, 'psi', HALF_BAND / PSI)
        stream = run.stack.models[SEGMENT] if role == 'learner' else run.record.reference
        count = len(stream)
        restarted = time.time()
        graph.restart(process)
        assert probe.spin_until(lambda s=stream, n=count: len(s) > n, 30.0), \
            f'the restarted {role} publishes nothing'
        resumed(f'the {role}', restarted, last_safe, 'the controller kept tracking',
                interrupted=False)

    # --- the driver: nothing is left pressurised on the plant side ---------------------------
    last_safe = run.last_safe()
    driver = run.process('driver')
    since = len(run.stack.diagnostics)
    killed = time.time()
    driver.kill()
    if twin is not None:
        assert probe.spin_until(lambda: bool(twin_vents(twin)), 3.0), twin.stderr()
        silent = twin_vents(twin)[-1]
        reliability.row('process', 'SIGKILL the driver during ff_fb tracking (serial twin)',
                        'the twin vented on its own watchdog (host silent), as firmware must '
                        '(bound: host timeout + one period + 0.1 s scheduling allowance)',
                        silent, 's', HOST_TIMEOUT + PERIOD + SCHEDULING)
    # The controller learns from the lost lease on actuation/owner that its grant is void, and
    # stops commanding before any new driver could take its commands. Timed by the stamp of its
    # own log line (wall time, as the kill's), not by when /diagnostics (1 Hz) says so.
    def released() -> float | None:
        match = re.search(r'\[WARN\] \[([0-9.]+)\] \[[^]]*ff_fb\]: disabled: the driver '
                          r'that granted the actuators of \S+ is gone',
                          run.process('ff_fb').stderr())
        return float(match.group(1)) if match else None

    assert probe.spin_until(lambda: released() is not None, OWNER_LEASE + 5.0), \
        run.status('ff_fb', since)
    reliability.row('process', f'SIGKILL the driver during ff_fb tracking ({where}): the '
                    'controller', "disabled itself: the driver's lease on actuation/owner was "
                    'lost (bound: two leases, as DDS checks a lease once per lease)',
                    released() - killed, 's', 2.0 * OWNER_LEASE)
    restarted = time.time()
    graph.restart(driver)
    assert probe.spin_until(lambda: sum(t > restarted for t, _ in run.applied[-30:]) > 20
                            and any(t > restarted for t, _ in run.measured[-30:]), 30.0), \
        'the restarted driver publishes nothing'
    first_measured = next(v for t, v in run.measured if t > restarted)
    since = len(run.stack.diagnostics)
    before_enable = time.time()
    enabled = run.enable(since)
    applied_before = [v for t, v in run.applied if restarted < t < before_enable]
    reliability.row(
        'process', f'SIGKILL the driver during ff_fb tracking ({where}), restarted',
        'the plant came back vented; the new driver applied nothing until the controller was '
        'enabled again', max(max(v) for v in [first_measured, *applied_before]) / PSI, 'psi',
        HALF_BAND / PSI)
    resumed('the driver', enabled, last_safe, 'enabled again')
    assert all(0.0 <= p <= MAX_PRESSURE for _, v in run.applied for p in v)
