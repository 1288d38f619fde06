"""What a session will start and what is checked before it starts anything."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from skin_bringup import container_file
from skin_bringup.processes import NodeLaunch, realtime_refusal
from skin_bringup.session_config import Checker, SessionConfig
from skin_model.config import ConfigError
from skin_ros.declarations.controller_parameters import ControllerParameters
from skin_ros.declarations.driver_parameters import DriverParameters
from skin_ros.declarations.estimator_parameters import EstimatorParameters
from skin_ros.declarations.learner_parameters import LearnerParameters
from skin_ros.declarations.reference_parameters import build_profile, ReferenceParameters
from skin_ros.declarations.viz_parameters import VizParameters
from skin_ros.names import RobotNames
from skin_ros.parameter_spec import check_values


def sim_time(config: SessionConfig) -> bool:
    """
    Tell whether the nodes run on the plant's clock (/clock from the sim backend's driver).

    On the simulator they do, unless ``driver.publish_clock`` is false: a bag of the session then
    times every sample as the nodes did, and ``skin_bag replay`` reproduces them exactly.
    """
    return config.backend == 'sim' and bool(config.parameters('driver').get('publish_clock',
                                                                               True))


def plan(config: SessionConfig, bag: Path | None) -> list[tuple[str, NodeLaunch]]:
    """Every process of the session, as (kind, launch), in the order they start."""
    experiment = config.experiment
    names = RobotNames(experiment.robot)
    common: dict[str, Any] = {'config': str(config.path)}
    clock: dict[str, Any] = {'use_sim_time': True} if sim_time(config) else {}
    out: list[tuple[str, NodeLaunch]] = []
    if bag is not None:
        # The recorder keeps wall time (it times by receipt and records /clock as a topic).
        out.append(('recorder', NodeLaunch(
            'recorder', 'skin_bag', 'record', namespace=names.namespace,
            parameters={**common, **config.parameters('recorder'), 'output': str(bag)})))
    driver = {**common, 'backend': config.backend, 'seed': config.seed,
              **({'publish_clock': True} if clock else {}), **config.parameters('driver')}
    # The control path: sample -> estimate -> command -> actuator.
    realtime = config.realtime
    if not config.remote_driver:
        out.append(('driver', NodeLaunch('driver', 'skin_driver', 'driver',
                                         namespace=names.namespace, parameters=driver,
                                         realtime=realtime)))
    common.update(clock)
    for segment in experiment.segments:
        ns = names.segment(segment.name).namespace
        out.append(('estimator', NodeLaunch(
            f'{segment.name}/estimator', 'skin_estimation', 'estimator', namespace=ns,
            parameters={**common, **config.parameters('estimator')}, realtime=realtime)))
    for segment in experiment.segments:
        ns = names.segment(segment.name).namespace
        out.append(('learner', NodeLaunch(
            f'{segment.name}/learner', 'skin_estimation', 'learner', namespace=ns,
            parameters={**common, **config.parameters('learner')})))
        for run in config.controllers:
            out.append(('controller', NodeLaunch(
                f'{segment.name}/{run.name}', 'skin_control', 'controller', namespace=ns,
                node_name=run.name,
                parameters={**common, **run.parameters.values, 'mode': run.mode},
                realtime=realtime)))
    if config.reference is not None:
        out.append(('reference', NodeLaunch(
            'reference', 'skin_control', 'reference', namespace=names.namespace,
            parameters={**common, **config.reference.values})))
    if config.view:
        out.append(('viz', NodeLaunch('viz', 'skin_viz', 'viz', namespace=names.namespace,
                                      parameters={**common, 'web': True,
                                                  **config.parameters('viz')})))
    return out


def compose(config: SessionConfig, launches: list[tuple[str, NodeLaunch]],
            directory: Path) -> list[tuple[str, NodeLaunch]]:
    """
    Return ``launches`` with their nodes put into containers as ``config.compose`` says.

    Each container's file (skin_bringup.container) is written into ``directory``; its nodes get
    the names, namespaces and parameters their own launches have. 'per_segment' holds each
    segment's estimator, learner and controllers, started where its estimator would start (the
    controllers with it, disabled until their run); 'all' every node but the recorder, which
    keeps a process of its own so the bag closes whatever the others do.
    """
    if config.compose == 'separate':
        return launches
    segments = [s.name for s in config.experiment.segments]

    def group(launch: NodeLaunch) -> str | None:
        if config.compose == 'all':
            return None if launch.executable == 'record' else 'container'
        head = launch.label.split('/', 1)[0]
        return f'{head}/container' if head in segments else None

    groups: dict[str, list[NodeLaunch]] = {}
    out: list[tuple[str, NodeLaunch]] = []
    for kind, launch in launches:
        label = group(launch)
        if label is None:
            out.append((kind, launch))
            continue
        if label not in groups:
            groups[label] = []
            out.append(('container', NodeLaunch(label, 'skin_bringup', 'container')))
        groups[label].append(launch)
    for index, (kind, launch) in enumerate(out):
        if kind != 'container':
            continue
        path = container_file.write(directory / f'{launch.file_stem}.nodes.yaml', [
            container_file.Entry(n.package, n.executable, n.node_name, n.namespace, n.parameters)
            for n in groups[launch.label]])
        # One executor runs them all: the container is as urgent as its most urgent node.
        out[index] = (kind, NodeLaunch(launch.label, 'skin_bringup', 'container',
                                       arguments=(str(path),),
                                       realtime=max(n.realtime for n in groups[launch.label])))
    return out


def recorded(config: SessionConfig, topic: str) -> bool:
    """Tell whether the session's recorder records ``topic`` (its selection, as it makes it)."""
    from skin_bag.selection import TopicSelection
    from skin_ros.declarations.recorder_parameters import RecorderParameters
    from skin_ros.parameter_spec import compile_pattern

    params = check_values(RecorderParameters, {'config': '', **config.parameters('recorder')})
    return TopicSelection(params.robot or config.experiment.robot,
                          frozenset(params.named_topics), compile_pattern('regex', params.regex),
                          compile_pattern('exclude', params.exclude), params.all_topics,
                          params.include_hidden).wants(topic)


def node_checkers() -> dict[str, Checker]:
    """Each node's own parameter checks, so that a wrong value fails before anything starts."""
    # The recorder's declaration is still in its node module (with rclpy): imported when needed.
    from skin_ros.declarations.recorder_parameters import RecorderParameters

    def checker(schema: type[Any], then: Callable[[Any], object] | None = None) -> Checker:
        def check(values: Mapping[str, Any]) -> object:
            snapshot = check_values(schema, {'config': '', **values})
            return then(snapshot) if then is not None else snapshot
        return check

    return {
        'driver': checker(DriverParameters),
        'estimator': checker(EstimatorParameters),
        'learner': checker(LearnerParameters),
        'controller': checker(ControllerParameters),
        'reference': checker(ReferenceParameters, build_profile),
        'viz': checker(VizParameters),
        'recorder': checker(RecorderParameters),
    }


def profile_duration(config: SessionConfig) -> float:
    """Return the reference profile's length, s (what each controller tracks)."""
    if config.reference is None:
        return 0.0
    return build_profile(check_values(ReferenceParameters, dict(config.reference.values))).duration


def driver_settings(config: SessionConfig) -> DriverParameters:
    """Return the driver's settings as it will take them (its defaults under the experiment's)."""
    driver_values = {**config.parameters('driver'), 'backend': config.backend}
    return check_values(DriverParameters, {'config': '', **driver_values})


def preflight(config: SessionConfig) -> None:
    """Refuse a device that cannot be there before anything starts (ConfigError names it)."""
    settings = driver_settings(config)
    source = config.experiment.source
    if config.backend == 'serial':
        port = settings.port
        if not Path(port).exists():
            raise ConfigError(source, 'session.driver.port',
                              f'no serial port {port!r}: is the bridge plugged in? (set the port '
                              'with --port or session.driver.port)')
    if config.backend == 'i2c':
        bus = settings.i2c_bus
        if bus != 'sim' and not Path(bus).exists():
            raise ConfigError(source, 'session.driver.i2c_bus',
                              f'no I2C bus {bus!r} (set it with --i2c-bus or '
                              'session.driver.i2c_bus)')


def check_realtime(config: SessionConfig) -> None:
    """Refuse ``realtime`` this user may not set, before anything starts (ConfigError)."""
    if config.realtime:
        refusal = realtime_refusal(config.realtime)
        if refusal is not None:
            raise ConfigError(config.experiment.source, 'session.realtime',
                              f'SCHED_FIFO priority {config.realtime} is not permitted here: '
                              f'{refusal}; set 0 to run without it')


def sim_truth(config: SessionConfig) -> dict[str, tuple[float, float]]:
    """
    Return the sim's K_b per segment, (with gravity, material's), N m^2; empty off the sim.

    With gravity is what a learner on the real plant would find: the base of a hanging stack
    reads stiffer (2019 §V-C), and learning is judged against it.
    """
    if config.backend != 'sim':
        return {}
    from skin_sim.plant import Plant

    plant = Plant.from_experiment(config.experiment, seed=config.seed)
    return {s.name: (plant.apparent_bending_stiffness(i), plant.true_bending_stiffness(i))
            for i, s in enumerate(config.experiment.segments)}
