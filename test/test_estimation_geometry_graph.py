"""Graph test: the estimator learns segment geometry in situ (2019 §V-A, Eq 4) on the sim."""

import pytest

from skin_interfaces.srv import LearnGeometry
from skin_testing.estimation_stack import Stack, write_experiment, write_short_skins

#: (diameter, length) in m of the true segments, across 35-45 mm and 80-120 mm.
CASES = [(0.035, 0.080), (0.040, 0.100), (0.045, 0.120), (0.045, 0.080)]


@pytest.mark.graph
def test_geometry_is_learned_across_diameters_and_lengths(graph, tmp_path):
    nominal_short, true_short = write_short_skins(tmp_path)
    stacks = []
    for diameter, length in CASES:
        robot = f'd{diameter * 1e3:.0f}l{length * 1e3:.0f}'
        short = length < 0.09
        config = write_experiment(
            tmp_path, robot,
            skin=str(nominal_short) if short else 'paper_2019',
            truth={'radius': diameter / 2.0, 'length': length,
                   'skin': str(true_short) if short else 'paper_2019'})
        # The configured radius and length stay at the packaged 17.5 mm x 100 mm: the
        # estimator must find the real ones, not echo the file.
        stacks.append((Stack(graph, config, robot, learner=False), diameter / 2.0, length))
    probe = graph.probe
    assert probe.spin_until(lambda: all(s.geometry for s, _, _ in stacks), 40.0), \
        'no start-up geometry from every estimator'
    figures = []
    for stack, radius, length in stacks:
        first = stack.geometry[-1]
        client = probe.wait_for_service(LearnGeometry, stack.names.learn_geometry)
        response = probe.call(client, LearnGeometry.Request(duration=0.0), timeout=20.0)
        assert response.success, response.message
        for label, measured in (('start-up', first), ('learn_geometry', response)):
            radius_error = abs(measured.radius - radius)
            length_error = abs(measured.length - length)
            figures.append(f'{stack.robot} {label}: r error {radius_error * 1e3:.3f} mm, '
                           f'l error {length_error * 1e3:.3f} mm')
            assert radius_error <= 0.5e-3, figures[-1]
            assert length_error <= 1.0e-3, figures[-1]
            for rest in measured.rest_lengths:
                assert abs(rest - length) <= 1.5e-3, (stack.robot, list(measured.rest_lengths))
    print('\n'.join(figures))
