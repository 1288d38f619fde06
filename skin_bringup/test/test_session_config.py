"""Experiment files for the session command: the demo, campaigns, overrides and every refusal."""

import json
import math
import os
from pathlib import Path

import pytest

from skin_bringup import session
from skin_bringup.paper import compare_2019
from skin_bringup.processes import ProcessGroup
from skin_bringup.session import main, node_checkers, plan, profile_duration, sim_truth
from skin_bringup.session_config import check_nodes, load_campaign, load_session
from skin_bringup.summary import (
    markdown,
    segment_rows,
    SegmentFigures,
    SessionSummary,
    tracking_rows,
    TrackingFigures,
)
from skin_model.config import ConfigError
from skin_ros.names import CONTROLLER_ENABLE, DEVICE_SUBJECT, RobotNames, status_name

CONFIG = Path(__file__).resolve().parent.parent / 'config'
DEMO = CONFIG / 'demo.yaml'
ROBOT = RobotNames('skin')
SEG = ROBOT.segment('seg0')


def _edited(tmp_path, old, new, name='bad.yaml', source=DEMO):
    text = source.read_text()
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new))
    return path


def test_demo_is_the_two_segment_stack_learning_then_ff_fb():
    config = load_session(DEMO)
    assert [s.name for s in config.experiment.segments] == ['seg0', 'seg1']
    assert config.backend == 'sim' and config.seed == 7 and config.record
    assert config.learning.geometry and config.learning.stiffness == ('seg0', 'seg1')
    assert [(c.name, c.mode) for c in config.controllers] == [('ff_fb', 'ff_fb')]
    # staircase of 1 level on two axes at 3 s a level: rest, 8 levels, the last hold.
    assert profile_duration(config) == pytest.approx(27.0)
    check_nodes(config, node_checkers())


def test_plan_starts_the_sensing_path_first_and_names_every_node():
    config = load_session(DEMO)
    launches = plan(config, Path('/tmp/bag'))
    assert [kind for kind, _ in launches] == [
        'recorder', 'driver', 'estimator', 'estimator', 'learner', 'controller', 'learner',
        'controller', 'reference']
    labels = [launch.label for _, launch in launches]
    assert len(set(labels)) == len(labels)
    controller = launches[5][1]
    assert (controller.namespace, controller.node_name) == (SEG.namespace, 'ff_fb')
    assert controller.parameters['mode'] == 'ff_fb'
    assert all(launch.parameters['config'] == str(DEMO) for _, launch in launches)
    assert [k for k, _ in plan(config, None)][0] == 'driver'


def test_a_remote_driver_session_starts_everything_but_the_driver(tmp_path, capsys):
    config = load_session(DEMO, ['remote_driver=true'])
    assert 'driver' not in [kind for kind, _ in plan(config, Path('/tmp/bag'))]
    # Its device is on the other machine: a serial port missing here is not checked.
    main([str(DEMO), '--check', '--remote-driver', '--backend', 'serial', '--port',
          str(tmp_path / 'no_such_port')])
    out = capsys.readouterr().out
    assert '8 nodes: recorder, seg0/estimator' in out and 'driver' not in out


def test_remote_driver_must_be_true_or_false():
    with pytest.raises(ConfigError, match=r'remote_driver.*expected true or false, got .yes.'):
        load_session(DEMO, ['remote_driver="yes"'])


def test_sim_truth_gives_the_gravity_loaded_and_the_material_stiffness():
    truth = sim_truth(load_session(DEMO))
    apparent, material = truth['seg0']
    assert material == pytest.approx(0.105)  # Smooth-Sil 935's preset
    assert apparent > material * 1.05  # the hanging base reads stiffer (2019 §V-C)
    assert sim_truth(load_session(DEMO, ['backend=serial'])) == {}


@pytest.mark.parametrize(('old', 'new', 'field', 'what'), [
    ('  record: true', '  recrod: true', 'session.recrod', 'unknown field'),
    ('backend: sim ', 'backend: simulated ', 'session.backend', 'one of sim, serial, i2c'),
    ('stiffness: [seg0, seg1]', 'stiffness: [seg0, seg2]', 'session.learn.stiffness',
     "segment 'seg2' is not in the experiment"),
    ('stiffness: [seg0, seg1]', 'stiffness: [seg0, seg0]', 'session.learn.stiffness',
     'named twice'),
    ('      mode: ff_fb ', '      mode: feedforward ', r'session.control\[0\].mode',
     'one of ff, fb, ff_fb'),
    ('  seed: 7 ', '  seed: seven ', 'session.seed', 'integer'),
    ('  record: true', '  record: yes please', 'session.record', 'true or false'),
    ('format: 1', 'format: 2', 'format', 'format 1'),
    ('radius: 0.0175            # m, nominal; learned\n    length',
     'radius: -0.0175\n    length', r'segments\[0\].radius', 'm'),
])
def test_a_malformed_file_names_file_and_field(tmp_path, old, new, field, what):
    path = _edited(tmp_path, old, new)
    with pytest.raises(ConfigError, match=rf'bad\.yaml: {field}') as caught:
        load_session(path)
    assert what in str(caught.value)


@pytest.mark.parametrize(('old', 'new', 'field', 'what'), [
    ('    dwell: 3.0 ', '    dwell: -3.0 ', 'session.reference.dwell', 's'),
    ('    step: 1.0 ', '    step: fast ', 'session.reference.step', ''),
    ('      mode: ff_fb ', '      mode: ff_fb\n      parameters: {kp: -1.0}\n',
     r'session.control\[0\].parameters.kp', 'Pa per 1/m'),
    ('      mode: ff_fb ', '      mode: ff_fb\n      parameters: {segment: seg1}\n',
     r'session.control\[0\].parameters.segment', 'set by the session itself'),
    ('  record: true', '  record: true\n  driver: {max_pressur: 1.0}',
     'session.driver', 'max_pressur'),
    ('  record: true', '  record: true\n  recorder: {flush_period: 5.0}',
     'session.recorder.flush_period', 's'),
])
def test_a_node_parameter_the_node_would_refuse_is_refused_first(tmp_path, old, new, field,
                                                                 what):
    path = _edited(tmp_path, old, new)
    with pytest.raises(ConfigError, match=rf'bad\.yaml: {field}') as caught:
        check_nodes(load_session(path), node_checkers())
    assert what in str(caught.value)


def test_overrides_are_yaml_and_checked_like_the_file():
    config = load_session(DEMO, ['reference.dwell=2.0', 'learn.stiffness=[seg1]',
                                 'driver.port="on"', 'seed=3', 'record=false'])
    assert config.reference.values['dwell'] == 2.0
    assert config.learning.stiffness == ('seg1',)
    assert config.parameters('driver')['port'] == 'on'  # a quoted name stays a string
    assert config.seed == 3 and not config.record
    with pytest.raises(ConfigError, match='session.learn.stiffness'):
        load_session(DEMO, ['learn.stiffness=[seg9]'])
    with pytest.raises(ConfigError, match='expected path=value'):
        load_session(DEMO, ['dwell'])
    with pytest.raises(ConfigError, match=r'session.reference.dwell: .*not YAML'):
        load_session(DEMO, ['reference.dwell=[1'])


def test_the_paper_campaign_runs_both_presets_and_the_stack():
    campaign = load_campaign(CONFIG / 'paper.yaml')
    assert campaign.compare == 'paper_2019'
    assert [r.name for r in campaign.runs] == ['paper_dragon', 'paper_smooth', 'paper_stack']
    # Five seeds from each run's own (7), run seed by seed.
    assert campaign.seed_count == 5
    assert [campaign.run_seeds(i) for i in range(3)] == [(7, 8, 9, 10, 11)] * 3
    sessions = campaign.sessions()
    assert [(c.name, c.seed) for c in sessions[:4]] == [
        ('paper_dragon', 7), ('paper_smooth', 7), ('paper_stack', 7), ('paper_dragon', 8)]
    assert len(sessions) == 15 and sessions[-1].seed == 11
    single = campaign.runs[0]
    assert [(c.name, c.mode) for c in single.controllers] == [
        ('ff_generalized', 'ff'), ('ff', 'ff'), ('fb', 'fb'), ('ff_fb', 'ff_fb')]
    assert single.controllers[0].parameters.values == {'stiffness_source': 'fixed'}
    for run in campaign.runs:
        check_nodes(run, node_checkers())


def test_a_campaign_names_a_missing_run_and_refuses_twin_names(tmp_path):
    path = tmp_path / 'campaign.yaml'
    path.write_text('format: 1\nruns: [nothere.yaml]\n')
    with pytest.raises(ConfigError, match=r'campaign\.yaml: runs\[0\]: no such file'):
        load_campaign(path)
    path.write_text(f'format: 1\nruns: [{DEMO}, {DEMO}]\n')
    with pytest.raises(ConfigError, match='distinct session names'):
        load_campaign(path)
    path.write_text(f'format: 1\nruns: [{DEMO}]\ncompare: paper_2020\n')
    with pytest.raises(ConfigError, match='compare'):
        load_campaign(path)


def test_a_campaign_without_seeds_runs_each_run_once_with_its_own_seed(tmp_path):
    path = tmp_path / 'campaign.yaml'
    path.write_text(f'format: 1\nruns: [{DEMO}]\n')
    campaign = load_campaign(path, ['seed=3'])
    assert campaign.seed_count == 1 and campaign.run_seeds(0) == (3,)
    assert [c.seed for c in campaign.sessions()] == [3]


def test_campaign_seeds_as_a_count_or_a_list(tmp_path):
    smooth = _edited(tmp_path, 'seed: 7', 'seed: 20', 'smooth.yaml',
                     CONFIG / 'paper' / 'smooth.yaml')
    path = tmp_path / 'campaign.yaml'
    runs = f'runs: [{CONFIG / "paper" / "dragon.yaml"}, {smooth}]\n'
    path.write_text(f'format: 1\n{runs}seeds: 3\n')
    campaign = load_campaign(path)
    # A count: consecutive from each run's own seed (an override moves them).
    assert [campaign.run_seeds(i) for i in range(2)] == [(7, 8, 9), (20, 21, 22)]
    assert [(c.name, c.seed) for c in campaign.sessions()] == [
        ('paper_dragon', 7), ('paper_smooth', 20), ('paper_dragon', 8), ('paper_smooth', 21),
        ('paper_dragon', 9), ('paper_smooth', 22)]
    assert load_campaign(path, ['seed=40']).run_seeds(1) == (40, 41, 42)
    # A list: the same seeds for every run, whatever its own.
    path.write_text(f'format: 1\n{runs}seeds: [7, 8, 9, 10, 11]\n')
    campaign = load_campaign(path)
    assert campaign.seed_count == 5
    assert campaign.run_seeds(0) == campaign.run_seeds(1) == (7, 8, 9, 10, 11)
    assert [c.seed for c in campaign.sessions()][:3] == [7, 7, 8]
    assert campaign.runs[1].seed == 20  # the runs themselves keep their own


@pytest.mark.parametrize('value', ['0', '101', 'true', '2.5', '[]', '[7, -1]', '[7, x]',
                                   '{a: 1}', '[7, true]', '[2147483648]'])
def test_campaign_seeds_of_the_wrong_form_are_refused_naming_the_field(tmp_path, value):
    path = tmp_path / 'campaign.yaml'
    path.write_text(f'format: 1\nruns: [{DEMO}]\nseeds: {value}\n')
    with pytest.raises(ConfigError, match=r'campaign\.yaml: seeds: expected a count of seeds, '
                                          r'1\.\.100 .* or a list of distinct seeds'):
        load_campaign(path)


def test_campaign_seeds_refuse_twins_and_a_count_from_the_sim_seed(tmp_path):
    path = tmp_path / 'campaign.yaml'
    path.write_text(f'format: 1\nruns: [{DEMO}]\nseeds: [7, 8, 7]\n')
    with pytest.raises(ConfigError, match=r'seeds: expected distinct seeds, got \[7, 8, 7\]'):
        load_campaign(path)
    path.write_text(f'format: 1\nruns: [{DEMO}]\nseeds: 3\n')
    with pytest.raises(ConfigError, match=r"seeds: a count counts up from each run's seed, but "
                                          r'runs\[0\] .* has seed -1 .* give the seeds as a list'):
        load_campaign(path, ['seed=-1'])
    with pytest.raises(ConfigError, match='seeds: 3 seeds from runs\\[0\\].s seed 2147483646'):
        load_campaign(path, ['seed=2147483646'])
    path.write_text(f'format: 1\nruns: [{DEMO}]\nseed: [7, 8]\n')  # a typo
    with pytest.raises(ConfigError, match='seed: unknown field'):
        load_campaign(path)


def test_main_refuses_a_malformed_file_before_starting_anything(tmp_path, monkeypatch, capsys):
    started = []
    monkeypatch.setattr(ProcessGroup, 'start',
                        lambda self, launch: started.append(launch))
    path = _edited(tmp_path, '    dwell: 3.0 ', '    dwell: -3.0 ')
    with pytest.raises(SystemExit) as exited:
        main([str(path), '--output', str(tmp_path / 'sessions')])
    assert exited.value.code == 2
    out = capsys.readouterr().out
    assert 'not started' in out and 'bad.yaml' in out and 'session.reference.dwell' in out
    assert started == [] and not (tmp_path / 'sessions').exists()


def test_main_refuses_a_serial_port_that_is_not_there(tmp_path, capsys):
    with pytest.raises(SystemExit) as exited:
        main([str(DEMO), '--backend', 'serial', '--port', str(tmp_path / 'ttyACM9'),
              '--output', str(tmp_path)])
    assert exited.value.code == 2
    out = capsys.readouterr().out
    assert 'session.driver.port' in out and 'ttyACM9' in out


def test_check_prints_the_plan_and_starts_nothing(tmp_path, capsys):
    main([str(DEMO), '--check', '--view', '--output', str(tmp_path / 'out')])
    out = capsys.readouterr().out
    assert '10 nodes' in out and 'viz' in out and 'seg1/ff_fb' in out
    assert not (tmp_path / 'out').exists()


def _summary():
    summary = SessionSummary(name='demo', experiment=str(DEMO), backend='sim', folder='/x',
                             segments=[SegmentFigures('seg0', 0.0175, 0.1, 0.4, 0.066, 0.001,
                                                      0.0016, 12, 'learned', 0.065, 0.065)])
    summary.tracking.append(TrackingFigures('seg0', 'ff_fb', 'ff_fb', 0.1, 0.2, 0.5, 0.4, 0.05,
                                            8, 8, 0.09, 0.04))
    return summary


def test_summary_round_trips_and_prints_labelled_units(tmp_path):
    summary = _summary()
    summary.write(tmp_path / 'summary.json')
    back = SessionSummary.read(tmp_path / 'summary.json')
    assert json.dumps(back.to_dict()) == json.dumps(summary.to_dict())  # nan != nan
    (row,) = segment_rows(summary)
    assert row[:4] == ['seg0', '17.50', '100.0', '66.0 +/- 1.6'] and row[6] == '65.0 (+1.5 %)'
    (track,) = tracking_rows(summary)
    assert track[:5] == ['seg0', 'ff_fb', '0.100', '0.50', '8/8'] and track[7] == ''
    summary.tracking[0].latency_p99, summary.tracking[0].latency_max = 4.17, 6.44
    assert tracking_rows(summary)[0][7] == '4.2 / 6.4'
    assert 'latency p99 / max (ms)' in markdown(summary)
    assert 'kN mm^2' in markdown(summary)


def _single(material_file, errors):
    config = load_session(CONFIG / 'paper' / material_file)
    summary = SessionSummary(name=config.name, experiment='', backend='sim', folder='',
                             segments=[SegmentFigures('seg0', bending_stiffness=0.07,
                                                      ci95=0.002, source='learned',
                                                      truth=0.066, material_truth=0.065)])
    for controller, error in errors.items():
        summary.tracking.append(TrackingFigures('seg0', controller, '', error_per_second=error,
                                                settling_time=0.5, steps=8, settled=8))
    return config, summary


def test_comparison_sets_ours_beside_the_paper_and_judges_the_order():
    dragon = _single('dragon.yaml', {'ff_generalized': 0.20, 'ff': 0.25, 'fb': 0.30,
                                     'ff_fb': 0.10})
    smooth = _single('smooth.yaml', {'ff_generalized': 0.40, 'ff': 0.20, 'fb': 0.15,
                                     'ff_fb': math.nan})
    comparison = compare_2019([dragon, smooth])
    assert [r[5] for r in comparison.stiffness] == ['70.0 +/- 2.0'] * 2
    assert [r[1] for r in comparison.stiffness] == ['7', '7']  # the seed
    assert comparison.stiffness[0][8] == '65 +/- 4, 69 +/- 2'
    ff_row = next(r for r in comparison.settling if r[0] == 'Dragon Skin 10 Slow'
                  and r[1] == 'ff')
    assert ff_row[7] == '0.4 +/- 0.5'
    assert ff_row[2:5] == ['1', '0.50', 'one seed: no interval']
    # One seed: the differences are stated, but no finding is judged on them.
    judged = {(d['material'], d['better'], d['worse']): (d['differences'], d['verdict'])
              for d in comparison.data['order']}
    assert judged == {
        ('dragon_skin_10_slow', 'ff_generalized', 'ff'): (pytest.approx([0.05]), 'one seed: '
                                                                                 'no interval'),
        ('dragon_skin_10_slow', 'fb', 'ff'): (pytest.approx([-0.05]), 'one seed: no interval'),
        ('dragon_skin_10_slow', 'ff_fb', 'fb'): (pytest.approx([0.2]), 'one seed: no interval'),
        ('smooth_sil_935', 'ff', 'ff_generalized'): (pytest.approx([0.2]), 'one seed: no '
                                                                           'interval'),
        ('smooth_sil_935', 'fb', 'ff'): (pytest.approx([0.05]), 'one seed: no interval'),
        ('smooth_sil_935', 'ff_fb', 'fb'): ([pytest.approx(math.nan, nan_ok=True)], 'no data'),
    }
    assert all(r[7] in ('one seed: no interval', 'no data') for r in comparison.order)
    assert comparison.stack == []


def test_comparison_lists_the_stack_without_paper_figures():
    config = load_session(CONFIG / 'paper' / 'stack.yaml')
    summary = SessionSummary(name=config.name, experiment='', backend='sim', folder='',
                             segments=[SegmentFigures('seg0'), SegmentFigures('seg1')])
    for segment in ('seg0', 'seg1'):
        summary.tracking.append(TrackingFigures(segment, 'ff_fb', 'ff_fb', error_per_second=0.05,
                                                settling_time=0.2, steps=8, settled=8,
                                                truth_steady_error=0.03))
    comparison = compare_2019([(config, summary)])
    assert [row[2:6] for row in comparison.stack] == [
        ['seg0', 'Smooth-Sil 935', 'base', 'ff_fb'],
        ['seg1', 'Dragon Skin 10 Slow', 'top', 'ff_fb']]
    assert comparison.settling == [] and comparison.order == []


class _Dead:
    def reason(self):
        return 'seg0/estimator killed by signal SIGKILL: (its last line)'


class _NoExecutor:
    def spin_once(self, timeout_sec=0.0):
        pass


class _NeverReady:
    srv_name = SEG.controller(CONTROLLER_ENABLE, 'ff_fb')

    def service_is_ready(self):
        return False


def _waiting_session(tmp_path, monkeypatch):
    """A Session whose client waits for real (SessionClient.spin_until) on nothing, a node dead."""
    import io
    import threading

    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
    from rich.console import Console

    from skin_bringup.client import SegmentWatch, SessionClient, Watch
    from skin_ros.context import ContextNode

    config = load_session(DEMO, ['device_timeout=5.0'])
    run = session.Session(config, session.Display(Console(file=io.StringIO())),
                          threading.Event(), 0.0, tmp_path)
    client = object.__new__(SessionClient)
    client.stop, client.check = threading.Event(), run._check
    client.context_node = object.__new__(ContextNode)  # no rclpy context: nothing to spin
    client.context_node.executor, client.watch = _NoExecutor(), Watch()
    client.watch.segments = {name: SegmentWatch() for name in ('seg0', 'seg1')}
    client.service = lambda srv_type, name: _NeverReady()
    status = DiagnosticStatus(name=status_name('driver', ROBOT.label(DEVICE_SUBJECT)),
                              message='connecting',
                              values=[KeyValue(key='connected', value='false')])
    client.watch.statuses[status.name] = status
    run.client = client
    monkeypatch.setattr(run.group, 'died', lambda: [_Dead()])
    return run


@pytest.mark.parametrize('wait', ['device', 'enable', 'learner'])
def test_a_node_dying_during_a_timed_wait_is_the_reason_not_the_timeout(tmp_path, monkeypatch,
                                                                        wait):
    # Each of these waits turns its own timeout into a reason of its own ("never answered",
    # "would not enable"); a node's death meanwhile was turned into that too.
    from skin_bringup.client import SessionError

    run = _waiting_session(tmp_path, monkeypatch)
    step = {'device': run._wait_for_device, 'enable': lambda: run._enable('seg0', 'ff_fb'),
            'learner': lambda: run._learn_segment('seg0')}[wait]
    with pytest.raises(SessionError, match=r'^seg0/estimator killed by signal SIGKILL'):
        step()


def test_a_controller_that_disabled_itself_while_tracking_stops_the_session(tmp_path,
                                                                           monkeypatch):
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    from skin_bringup.client import SessionError

    run = _waiting_session(tmp_path, monkeypatch)
    monkeypatch.setattr(run.group, 'died', lambda: [])
    watch = run.client.watch
    name = status_name('ff_fb', SEG.label)

    def report(message, enabled, at):
        watch.statuses[name] = DiagnosticStatus(name=name, message=message, values=[
            KeyValue(key='enabled', value=enabled)])
        watch.received[name] = at

    report('disabled', 'false', 10.0)  # from before the enable: not a loss
    run.enabled[('seg0', 'ff_fb')] = 11.0
    run._check()
    report('ff_fb control enabled', 'true', 12.0)
    run._check()
    report('disabled: the driver took back the actuators of skin/seg0', 'false', 13.0)
    with pytest.raises(SessionError, match=r'^seg0/ff_fb stopped controlling: disabled: the '
                                           r'driver took back'):
        run._check()


class _Refused:
    accepted = False


class _RefusingServer:
    """An action client whose server is there and refuses every goal (rclpy's rejection)."""

    def server_is_ready(self):
        return True

    def send_goal_async(self, goal, feedback_callback=None):
        from rclpy.task import Future

        future = Future()
        future.set_result(_Refused())
        return future


@pytest.mark.parametrize(('said', 'reason'), [
    ('the driver did not grant the actuators: the driver did not answer '
     '/skin/seg0/actuation/claim within 2 s',
     'seg0 learn_stiffness: goal refused: the driver did not grant the actuators: the driver did '
     'not answer /skin/seg0/actuation/claim within 2 s'),
    (None, 'seg0 learn_stiffness: goal refused'),  # the learner said nothing since: no reason
])
def test_a_refused_learning_goal_stops_the_session_with_the_learners_reason(
        tmp_path, monkeypatch, said, reason):
    # An action's rejection carries no reason; the learner gives it on /diagnostics only, and
    # the session read none of it: "goal refused" was all a user saw when a lossy link kept the
    # driver's claim service from answering (issue 25, 20 % loss and 50 ms).
    import time

    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    from skin_bringup.client import SessionError
    from skin_bringup.session import session_learning

    run = _waiting_session(tmp_path, monkeypatch)
    monkeypatch.setattr(run.group, 'died', lambda: [])
    monkeypatch.setattr(session_learning, 'REASON_TIMEOUT', 0.2)
    client = run.client
    client.action = lambda action_type, name: _RefusingServer()
    client.now = lambda: 0.0
    name = status_name('learner', SEG.label)
    values = [KeyValue(key='ready', value='true')]
    if said is not None:
        values.append(KeyValue(key='last_rejection', value=said))
    client.watch.statuses[name] = DiagnosticStatus(name=name, values=values)
    # Reported after the goal was sent (an older reason would be another goal's).
    client.watch.received[name] = time.monotonic() + 60.0
    with pytest.raises(SessionError) as raised:
        run._learn_segment('seg0')
    assert str(raised.value) == reason


@pytest.mark.parametrize(('mode', 'expected'), [
    ('separate', ['recorder', 'driver', 'estimator', 'estimator', 'learner', 'controller',
                  'learner', 'controller', 'reference']),
    ('per_segment', ['recorder', 'driver', 'container', 'container', 'reference']),
    ('all', ['recorder', 'container']),
])
def test_compose_puts_the_nodes_into_containers_as_the_mode_says(tmp_path, mode, expected):
    from skin_bringup.container_file import load as load_container
    from skin_bringup.session.session_plan import compose

    config = load_session(DEMO, [f'compose={mode}'])
    launches = compose(config, plan(config, Path('/tmp/bag')), tmp_path)
    assert [kind for kind, _ in launches] == expected
    containers = [launch for kind, launch in launches if kind == 'container']
    held = [entry for launch in containers for entry in load_container(Path(launch.arguments[0]))]
    if mode == 'per_segment':
        assert [c.label for c in containers] == ['seg0/container', 'seg1/container']
        assert [(e.executable, e.namespace, e.name) for e in held[:3]] == [
            ('estimator', SEG.namespace, ''), ('learner', SEG.namespace, ''),
            ('controller', SEG.namespace, 'ff_fb')]
    if mode == 'all':
        assert [e.executable for e in held] == ['driver', 'estimator', 'estimator', 'learner',
                                                 'controller', 'learner', 'controller',
                                                 'reference']
    # Each node keeps its own parameters.
    assert all(e.parameters['config'] == str(DEMO) for e in held)


def test_compose_must_be_one_of_the_modes():
    with pytest.raises(ConfigError, match=r'compose: expected one of separate, per_segment, all, '
                                          r"got 'some'"):
        load_session(DEMO, ['compose=some'])


@pytest.mark.parametrize('mode', ['separate', 'per_segment', 'all'])
def test_realtime_is_given_to_the_control_path_and_the_containers_holding_it(tmp_path, mode):
    from skin_bringup.session.session_plan import compose

    assert load_session(DEMO).realtime == 0
    config = load_session(DEMO, [f'compose={mode}', 'realtime=12'])
    launches = compose(config, plan(config, Path('/tmp/bag')), tmp_path)
    given = {launch.label: launch.realtime for _, launch in launches}
    control = {'driver', 'seg0/estimator', 'seg1/estimator', 'seg0/ff_fb', 'seg1/ff_fb',
               'seg0/container', 'seg1/container', 'container'}
    # The recorder never: the bag waits for the loop, not the other way round.
    assert given == {label: 12 if label in control else 0 for label in given}
    assert given['recorder'] == 0


@pytest.mark.parametrize('value', ['-1', '100', '2.5', 'high'])
def test_realtime_must_be_off_or_a_fifo_priority(value):
    with pytest.raises(ConfigError, match=r'session.realtime: expected an integer in \[0, 99\] '
                                          r'\(0: off, else a SCHED_FIFO priority\)'):
        load_session(DEMO, [f'realtime={value}'])


def test_realtime_this_user_may_not_set_is_refused_before_anything_starts(tmp_path,
                                                                         monkeypatch):
    from skin_bringup.processes import realtime_refusal
    from skin_bringup.session.session_plan import check_realtime

    # A chrt that is refused as the kernel refuses an unprivileged user.
    chrt = tmp_path / 'chrt'
    chrt.write_text("#!/bin/sh\necho \"chrt: failed to set pid 0's policy: Operation not "
                    "permitted\" >&2\nexit 1\n")
    chrt.chmod(0o755)
    monkeypatch.setenv('PATH', f'{tmp_path}:{os.environ["PATH"]}')
    config = load_session(DEMO, ['realtime=10'])
    with pytest.raises(ConfigError, match=r"session.realtime: SCHED_FIFO priority 10 is not "
                                          r"permitted here: chrt: failed to set pid 0's policy: "
                                          r'Operation not permitted \(as root, or with an rtprio '
                                          r'limit .*\); set 0 to run without it'):
        check_realtime(config)
    check_realtime(load_session(DEMO))  # off: nothing is asked of the kernel
    monkeypatch.setenv('PATH', str(tmp_path / 'nowhere'))
    assert realtime_refusal(10) == 'chrt(1) is not installed (util-linux)'
