"""The learning steps of a running session: each segment's geometry at rest, then its stiffness."""

from __future__ import annotations

import math
import time
from typing import Any

from skin_bringup.client import (
    SessionClient,
    SessionError,
    SessionTimeoutError,
    StopRequestedError,
)
from skin_bringup.session.session_display import Display
from skin_bringup.session.session_report import Phase
from skin_bringup.session_config import SessionConfig
from skin_bringup.summary import SessionSummary
from skin_interfaces.action import LearnStiffness
from skin_interfaces.msg import SegmentModel
from skin_interfaces.srv import LearnGeometry
from skin_model.units import PSI
from skin_ros.diagnostics import NOT_READY_KEY, READY_KEY
from skin_ros.names import LEARN_GEOMETRY, SegmentNames

#: s to wait for the learner's reason for a refused goal: its next /diagnostics (1 Hz) and more.
REASON_TIMEOUT = 2.5

#: Longest wait for a service answer, s (the nodes answer in milliseconds when alive).
CALL_TIMEOUT = 10.0


def learn_geometry(ros: SessionClient, config: SessionConfig, display: Display,
                   summary: SessionSummary, phases: list[Phase]) -> None:
    """Learn every segment's geometry at once, when the experiment asks for it."""
    if not config.learning.geometry:
        return
    robot = config.experiment.robot
    segments = [s.name for s in config.experiment.segments]
    display.step('learning the geometry at rest (2019 Eq 4)')
    request = LearnGeometry.Request(duration=config.learning.geometry_duration)
    start = ros.now()
    clients = {s: ros.service(LearnGeometry, SegmentNames(robot, s).learn_geometry)
               for s in segments}
    for client in clients.values():
        ros.spin_until(client.service_is_ready, CALL_TIMEOUT,
                       f'service {client.srv_name}')
    futures = {s: c.call_async(request) for s, c in clients.items()}
    timeout = CALL_TIMEOUT + 2.0 * max(request.duration, 5.0)
    ros.spin_until(lambda: all(f.done() for f in futures.values()), timeout, LEARN_GEOMETRY)
    end = ros.now()
    for segment, future in futures.items():
        response = future.result()
        if not response.success:
            raise SessionError(f'{segment}: learn_geometry failed: {response.message}')
        figures = summary.segment(segment)
        figures.radius, figures.length = response.radius, response.length
        figures.curvature_offset = response.curvature_offset
        display.note(f'{segment}: r {response.radius * 1e3:.2f} mm, l '
                     f'{response.length * 1e3:.1f} mm, offset '
                     f'{response.curvature_offset:.2f} 1/m')
        phases.append(Phase('geometry', segment, start, end))



def learn_stiffness(ros: SessionClient, config: SessionConfig, display: Display,
                    summary: SessionSummary, phases: list[Phase], segment: str) -> None:
    """Learn one segment's bending stiffness and wait for its model to reach the controllers."""
    robot = config.experiment.robot
    learning = config.learning
    status = f'learner: {robot}/{segment}'
    values = ros.watch.values
    try:
        ros.spin_until(lambda: values(status).get(READY_KEY) == 'true', CALL_TIMEOUT * 3,
                       f'{segment} learner ready')
    except SessionTimeoutError:  # a death or a refusal meanwhile says so itself
        why = values(status).get(NOT_READY_KEY, 'no status')
        raise SessionError(f'{segment}: the learner is not ready: {why}') from None
    goal = LearnStiffness.Goal()
    goal.actuators = list(learning.actuators)
    goal.pressures = list(learning.pressures)
    goal.settle_timeout = learning.settle_timeout
    total = (len(learning.actuators) or 4) * (len(learning.pressures) or 3)
    display.step(f'{segment}: learning the bending stiffness, {total} steps (2019 §V-B)')
    progress = display.progress()
    task = progress.add_task(f'{segment} K_b', total=total)

    def feedback(message: Any) -> None:
        f = message.feedback
        progress.update(task, completed=f.step, total=f.total_steps)
        head = (f'{segment} step {f.step}/{f.total_steps}: actuator {f.actuator} at '
                f'{f.pressure / PSI:.1f} psi, {f.curvature:.2f} 1/m')
        if f.accepted:
            progress.console.print(f'  {head} -> K_b {f.sample * 1e3:.1f} kN mm^2',
                                   highlight=False)
        else:
            progress.console.print(f'  {head}: excluded ({f.note})', highlight=False)

    client = ros.action(LearnStiffness, SegmentNames(robot, segment).learn_stiffness)
    start = ros.now()
    began = time.monotonic()
    with progress:
        handle = ros.send_goal(
            client, goal, CALL_TIMEOUT, f'{segment} learn_stiffness', feedback,
            lambda sent: ros.said_since(f'learner: {robot}/{segment}', 'last_rejection', sent,
                                        REASON_TIMEOUT))
        try:
            response = ros.wait_future(handle.get_result_async(), learning.timeout,
                                       f'{segment} learning')
        except (StopRequestedError, SessionError):
            handle.cancel_goal_async()
            ros.spin_once()
            raise
    result = response.result
    phases.append(Phase('learning', segment, start, ros.now()))
    if not result.success:
        raise SessionError(f'{segment}: learning failed: {result.message}')
    figures = summary.segment(segment)
    figures.bending_stiffness = result.bending_stiffness
    figures.std, figures.ci95 = result.bending_stiffness_std, result.ci95
    figures.samples, figures.source = len(result.samples), 'learned'
    figures.learning_time = time.monotonic() - began
    truth = ''
    if not math.isnan(figures.truth):
        truth = (f' (sim with gravity {figures.truth * 1e3:.1f}, '
                 f'{figures.truth_error * 100:+.1f} %)')
    display.note(f'{segment}: K_b {result.bending_stiffness * 1e3:.1f} +/- '
                 f'{result.ci95 * 1e3:.1f} kN mm^2 from {len(result.samples)} samples '
                 f'in {figures.learning_time:.1f} s{truth}')
    wait_for_model(ros, segment, result.bending_stiffness)


def wait_for_model(ros: SessionClient, segment: str, stiffness: float) -> None:
    """Wait until the learned model is on the latched topic the controllers read."""
    seen = ros.watch.segments[segment]

    def published() -> bool:
        model = seen.model
        return (model is not None and model.stiffness_source == SegmentModel.LEARNED
                and math.isclose(model.bending_stiffness, stiffness, rel_tol=1e-9))

    ros.spin_until(published, CALL_TIMEOUT, f'{segment}: learned model on model')

