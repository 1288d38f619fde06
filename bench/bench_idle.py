"""Idle cost (issue 27): CPU of one segment's nodes at 100 Hz with nothing learning or enabled.

The graph is one simulated segment (the packaged default experiment): driver, estimator,
learner and an ff_fb controller that is never enabled, once on wall time and once on sim time as
a session on the simulator runs it (the driver publishing /clock each cycle, every node on
use_sim_time). Once every node reports on
/diagnostics and the controller says it is ready, each node's CPU is read from /proc over the
window. The learner and the disabled controller have a target each (2 % of a core, issue 27:
8.1 % and 5.9 % when it was filed); the driver and the estimator, which do the work, print beside
them.
"""

from __future__ import annotations

from pathlib import Path
import sys

from diagnostic_msgs.msg import DiagnosticArray
from figures import exit_status, report

from skin_ros.diagnostics import status_values
from skin_ros.names import DIAGNOSTICS, RobotNames, status_name
from skin_testing.graph import bench_graph, cpu_seconds

HERE = Path(__file__).resolve().parent
CONFIG = HERE.parent / 'skin_bringup' / 'config' / 'default.yaml'
SEG = RobotNames('skin').segment('seg0')
WARMUP = 3.0
WINDOW = 20.0
TARGET = 2.0  # % of a core, the learner's and the disabled controller's


def measure(sim_time: bool) -> dict[str, float]:
    """Each node's CPU over the window, % of a core."""
    common: dict[str, object] = {'config': str(CONFIG)}
    if sim_time:
        common['use_sim_time'] = True
    with bench_graph() as graph:
        nodes = {
            'driver': graph.start('skin_driver', 'driver', name='driver',
                                  params={**common, 'backend': 'sim',
                                          **({'publish_clock': True} if sim_time else {})}),
            'estimator': graph.start('skin_estimation', 'estimator', name='estimator',
                                     params=common, namespace=SEG.namespace),
            'learner': graph.start('skin_estimation', 'learner', name='learner',
                                   params=common, namespace=SEG.namespace),
            'controller': graph.start('skin_control', 'controller', name='controller',
                                      params={**common, 'mode': 'ff_fb'},
                                      namespace=SEG.namespace),
        }
        probe = graph.probe
        diagnostics = probe.collect(DiagnosticArray, DIAGNOSTICS, 50)

        def values(node: str) -> dict[str, str]:
            name = status_name(node, SEG.label)
            for array in reversed(diagnostics):
                for status in array.status:
                    if status.name == name:
                        return status_values(status)
            return {}

        # The learner ready (geometry measured, streams fresh); the controller reporting (its
        # readiness then waits for a reference, which nobody sends: it stays disabled).
        if not probe.spin_until(lambda: values('learner').get('ready') == 'true'
                                and 'enabled' in values('controller'), 60.0):
            raise RuntimeError(f'not ready: learner {values("learner")}, controller '
                               f'{values("controller")}')
        probe.spin_for(WARMUP)
        before = {name: cpu_seconds(p.pid) for name, p in nodes.items()}
        probe.spin_for(WINDOW)
        after = {name: cpu_seconds(p.pid) for name, p in nodes.items()}
    return {name: 100.0 * (after[name] - before[name]) / WINDOW for name in nodes}


def main() -> int:
    for sim_time, label in ((False, ''), (True, '.sim_time')):
        cpu = measure(sim_time)
        for name in ('driver', 'estimator'):
            report(f'idle{label}.{name}.cpu', cpu[name], '% of a core',
                   detail='does the work: 100 Hz sensing and curvature')
        clock = '; /clock (100 Hz) gated too' if sim_time else ''
        report(f'idle{label}.learner.cpu', cpu['learner'], '% of a core', TARGET,
               detail=f'no goal: its 100 Hz streams gated, no timer{clock}')
        report(f'idle{label}.controller_disabled.cpu', cpu['controller'], '% of a core', TARGET,
               detail=f'ff_fb never enabled: curvature and reference gated, no timer{clock}')
    return exit_status()


if __name__ == '__main__':
    sys.exit(main())
