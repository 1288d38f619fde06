"""The driver node: owns the device, serves every segment's sensors and actuators safely."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
import threading
import time
import traceback

from geometry_msgs.msg import Vector3Stamped
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from skin_driver.backend import Backend, Condition, DeviceError, Reading
from skin_driver.safety import check_reading, CommandGate, SetpointTracking, TRACKING_TOLERANCE
from skin_interfaces.srv import ClaimActuation
from skin_model.config import ConfigError, ExperimentConfig, load_experiment
from skin_ros.arrays import ACTUATOR_LABEL, array_message, SENSOR_LABEL
from skin_ros.declarations.driver_parameters import DriverParameters
from skin_ros.diagnostics import DiagnosticsPublisher, Level, printable, Status, subject_name
from skin_ros.messages import curvature_message
from skin_ros.names import CLOCK, CONTROLLER, DEVICE_SUBJECT, PRESSURE_COMMAND, RobotNames
from skin_ros.params import ParameterTable
from skin_ros.qos import (
    CLOCK_QOS,
    COMMAND_QOS,
    OWNER_QOS,
    STREAM_PUBLISHER_QOS,
)
from skin_ros.runner import run, SkinNode
from skin_sim.plant import MAX_CATCH_UP

#: First wait before reopening a device after a fault, s (doubles up to reconnect_max).
FIRST_BACKOFF = 0.05
#: The cycle rate counts as too slow below this fraction of the target, over RATE_WINDOW s.
MIN_RATE_FRACTION = 0.5
RATE_WINDOW = 1.0
#: A fault stays ERROR on /diagnostics at least this long, so a device that faults and recovers
#: between two reports is still seen to have faulted.
FAULT_HOLD = 2.0


BackendFactory = Callable[[DriverParameters, ExperimentConfig], Backend]


def make_backend(params: DriverParameters, experiment: ExperimentConfig) -> Backend:
    """Build the backend named by the ``backend`` parameter from the other parameters."""
    if params.backend == 'sim':
        from skin_driver.sim_backend import SimBackend
        from skin_sim.plant import Plant

        return SimBackend(Plant.from_experiment(experiment, seed=params.plant_seed),
                          time_scale=params.time_scale)
    if params.backend == 'serial':
        from skin_driver.serial_backend import SerialBackend

        return SerialBackend(
            port=params.port,
            baudrate=params.baudrate,
            segment_count=len(experiment.segments),
            max_pressure=experiment.max_pressure,
            reply_timeout=params.reply_timeout,
            max_missed=params.max_missed,
        )
    from skin_driver.i2c_backend import I2cBackend, smbus_factory

    if params.i2c_bus == 'sim':
        # The register-level model of the regulators and sensor boards on a simulated stack.
        from skin_driver.sim_backend import PlantClock
        from skin_sim.i2c_devices import SimulatedI2cBus
        from skin_sim.plant import Plant

        plant = Plant.from_experiment(experiment, seed=params.plant_seed)
        backend = I2cBackend(experiment, lambda: SimulatedI2cBus.for_experiment(plant, experiment),
                             experiment.max_pressure)
        return PlantClock(backend, plant, params.time_scale)
    return I2cBackend(experiment, smbus_factory(params.i2c_bus), experiment.max_pressure)


class Driver(SkinNode):
    def __init__(self, *, backend_factory: BackendFactory = make_backend,
                 **kwargs: object) -> None:
        super().__init__('driver', **kwargs)
        self.settings = ParameterTable(self, DriverParameters, self._apply)
        params = self.settings.values
        self.experiment = load_experiment(params.config)
        self.robot = self.experiment.robot
        self.segment_names = [s.name for s in self.experiment.segments]
        self.backend = backend_factory(params, self.experiment)
        limit = self.backend.limits().max_pressure
        if self.experiment.max_pressure > limit:
            raise ConfigError(
                self.experiment.source, 'max_pressure',
                f'{self.experiment.max_pressure:.0f} Pa is more than the {self.backend.name} '
                f'backend can deliver and measure ({limit:.0f} Pa)')
        self.settings.add_check(self._check)
        #: The stricter of the experiment's and the device's limit, Pa (the device may lower it
        #: when it is opened).
        self.device_max_pressure = limit
        self.gate = CommandGate(len(self.segment_names), self._max_pressure(params),
                                self._command_timeout(params))
        self.tracking = SetpointTracking(TRACKING_TOLERANCE * limit)
        self.period = 1.0 / params.rate

        self.names = RobotNames(self.robot)
        segments = [self.names.segment(s) for s in self.segment_names]
        self.raw_pubs = [self.create_publisher(Float64MultiArray, s.sensors_raw,
                                               STREAM_PUBLISHER_QOS) for s in segments]
        self.pressure_pubs = [self.create_publisher(
            Float64MultiArray, s.pressure_measured, STREAM_PUBLISHER_QOS) for s in segments]
        # What actually reached the device after the safety gate: the record of what was actuated.
        self.applied_pubs = [self.create_publisher(
            Float64MultiArray, s.pressure_applied, STREAM_PUBLISHER_QOS) for s in segments]
        self.truth_pubs = [self.create_publisher(
            Vector3Stamped, s.ground_truth_curvature, STREAM_PUBLISHER_QOS)
            for s in segments] if params.backend == 'sim' else []
        self.truth_frames = [s.frame for s in segments]
        self.owner_pubs = [self.create_publisher(String, s.owner, OWNER_QOS) for s in segments]
        self.clock_pub = (self.create_publisher(ClockMsg, CLOCK, CLOCK_QOS)
                          if params.publish_clock else None)
        for index, segment in enumerate(segments):
            self.create_subscription(Float64MultiArray, segment.pressure_command,
                                     self._command_callback(index), COMMAND_QOS)
            self.create_service(ClaimActuation, segment.claim, self._claim_callback(index))
        self.create_service(Trigger, self.names.estop, self._estop)
        self.create_service(Trigger, self.names.reset, self._reset)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # Ownership changes in the device thread too (a lapsed claim): publish them from here.
        self._published_owners = -1
        self.create_timer(0.05, self._publish_owners, clock=steady)
        self.diagnostics = DiagnosticsPublisher(self, self._diagnose)

        self._state_lock = threading.Lock()
        self.connected = False
        self.last_fault = ''
        self.faults = 0
        self._fault_at = -float('inf')
        self.reconnects = 0
        self._connected_at = float('inf')
        self.conditions: frozenset[Condition] = frozenset()
        self.condition_counts = dict.fromkeys(Condition, 0)
        self.segment_problems = [''] * len(self.segment_names)
        self._cycle_times: deque[float] = deque()
        self._device_time = 0.0  # s of device time the cycles have stepped (SetpointTracking)
        self._stop = threading.Event()
        self._loop = threading.Thread(target=self._device_thread, name='device', daemon=True)
        self._publish_owners()
        self._loop.start()
        self.get_logger().info(
            f'{params.backend} backend, {len(self.segment_names)} segment(s) under '
            f'{self.names.namespace}, '
            f'{params.rate:g} Hz, max_pressure {self.gate.max_pressure:g} Pa, '
            f'command_timeout {self.gate.command_timeout:g} s')

    # --- parameters -------------------------------------------------------------------------
    def _max_pressure(self, params: DriverParameters) -> float:
        return min(params.max_pressure or self.experiment.max_pressure, self.device_max_pressure)

    def _command_timeout(self, params: DriverParameters) -> float:
        return params.command_timeout or self.experiment.command_timeout

    def _check(self, params: DriverParameters) -> None:
        if params.max_pressure > self.experiment.max_pressure:
            raise ValueError(
                f"max_pressure: {params.max_pressure:g} Pa exceeds the experiment file's "
                f'{self.experiment.max_pressure:g} Pa (Pa, it may only be lowered)')

    def _apply(self, params: DriverParameters) -> None:
        self.gate.max_pressure = self._max_pressure(params)
        self.gate.command_timeout = self._command_timeout(params)
        self.period = 1.0 / params.rate

    # --- commands, claims and services ------------------------------------------------------
    def _command_callback(self, index: int) -> Callable[[Float64MultiArray], None]:
        name = self.segment_names[index]

        def callback(msg: Float64MultiArray) -> None:
            dims = msg.layout.dim
            reason: str | None
            if dims and dims[0].label != ACTUATOR_LABEL:
                reason = (f'{PRESSURE_COMMAND} layout label must be {ACTUATOR_LABEL!r}, '
                          f'got {printable(dims[0].label, 40)!r}')
                self.gate.reject(index, reason)
            else:
                reason = self.gate.submit(index, msg.data, time.monotonic())
            if reason is not None:
                self.get_logger().warning(f'{name}: rejected command: {reason}',
                                          throttle_duration_sec=1.0)

        return callback

    def _claim_callback(
        self, index: int
    ) -> Callable[[ClaimActuation.Request, ClaimActuation.Response], ClaimActuation.Response]:
        name = self.segment_names[index]
        names = self.names.segment(name)

        def callback(request: ClaimActuation.Request,
                     response: ClaimActuation.Response) -> ClaimActuation.Response:
            claimant = request.claimant
            if not (claimant.startswith('/') and claimant.isprintable() and len(claimant) <= 256):
                response.success = False
                response.message = (f'claimant must be the fully qualified node name of the '
                                    f'caller (e.g. {names.node(CONTROLLER)}), got '
                                    f'{printable(claimant, 60)!r}')
                self.refusals.refuse(names.claim, response.message)
            elif request.claim:
                response.success, response.message = self.gate.claim(index, claimant,
                                                                     time.monotonic())
            else:
                response.success, response.message = self.gate.release(index, claimant)
            response.owner = self.gate.owners()[index]
            self._publish_owners()
            verb = 'claim' if request.claim else 'release'
            self.get_logger().info(f'{name}: {verb} by {printable(claimant, 60)}: '
                                   f'{response.message}')
            return response

        return callback

    def _publish_owners(self) -> None:
        for publisher in self.owner_pubs:
            publisher.assert_liveliness()  # the lease of OWNER_QOS: this driver is alive
        version = self.gate.owner_version
        if version == self._published_owners:
            return
        self._published_owners = version
        for publisher, owner in zip(self.owner_pubs, self.gate.owners(), strict=True):
            publisher.publish(String(data=owner))

    def _estop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.gate.estop()
        self._publish_owners()
        self.get_logger().warning('estop: venting every actuator and revoking every claim, '
                                  'latched until reset')
        response.success = True
        response.message = 'vented every actuator and revoked every claim; latched until reset'
        return response

    def _reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        was = self.gate.estopped
        latched = any(self.segment_problems)
        self.gate.reset()
        self.tracking.reset()
        response.success = True
        response.message = ('estop released' if was else 'not estopped') + (
            '; regulator faults cleared, to be found again if they persist' if latched else '')
        return response

    # --- device loop (its own thread: device I/O never blocks the executor) ----------------
    def _device_thread(self) -> None:
        try:
            self._device_loop()
        except BaseException as error:  # the thread must never end unseen
            self._vent_quietly()
            self.fail(f'device thread ended: {type(error).__name__}: {error}')

    def _device_loop(self) -> None:
        backoff = FIRST_BACKOFF
        while not self._stop.is_set():
            try:
                if not self.connected:
                    self._open()
                    backoff = FIRST_BACKOFF
                self._run_cycles()
            except DeviceError as error:
                self._fault(str(error))
            except Exception as error:  # any defect vents and reconnects
                if self._stop.is_set() or not self.context.ok():
                    break  # the node is ending under this thread: publishing may fail now
                self._fault(f'{type(error).__name__}: {error}', traceback.format_exc())
            if self._stop.wait(backoff):
                break
            backoff = min(2.0 * backoff, self.settings.values.reconnect_max)

    def _open(self) -> None:
        self.backend.open()
        limits = self.backend.limits()
        if limits.watchdog_timeout is not None and limits.watchdog_timeout < self.period:
            self._close_quietly()
            raise DeviceError(
                f'refusing the device: its watchdog ({limits.watchdog_timeout * 1e3:.0f} ms) is '
                f"shorter than the driver's cycle ({self.period * 1e3:.0f} ms) and would vent "
                'between cycles')
        if limits.max_pressure < self.device_max_pressure:
            self.device_max_pressure = limits.max_pressure
            self.gate.max_pressure = self._max_pressure(self.settings.values)
            self.get_logger().warning(
                f'the device limits pressure to {limits.max_pressure:.0f} Pa: max_pressure is '
                f'now {self.gate.max_pressure:.0f} Pa')
        with self._state_lock:
            self.connected = True
            self.reconnects += 1
            self._connected_at = time.monotonic()

    def _run_cycles(self) -> None:
        """Cycle until stopped; a device fault or any other error leaves by an exception."""
        next_cycle = time.monotonic()
        stepped_at = next_cycle - self.period  # the first cycle gives the device one period
        owed = 0.0  # simulated time already given to an early watchdog cycle
        # Off /clock the stack runs on wall time, and a device's time passes with it however
        # late the host's cycle is: a real one's does, and the nodes are tuned to a plant that
        # keeps it (why: docs/decisions.md#plant-wall-time). On /clock the plant's own time is
        # the stack's, so it gets whole periods and a late cycle slows every node alike.
        wall_time = not self.settings.values.publish_clock
        while not self._stop.is_set():
            period = self.period
            deadline = self.gate.next_deadline()
            # Wake for a watchdog deadline between cycles: a vent must not wait for the cycle.
            wake = next_cycle if deadline is None else min(next_cycle, deadline + 1e-4)
            if self._stop.wait(max(0.0, wake - time.monotonic())):
                return
            now = time.monotonic()
            early = wake < next_cycle
            if wall_time:
                step = min(now - stepped_at, MAX_CATCH_UP)
            else:
                step = (now - (next_cycle - period) - owed) if early else period - owed
            stepped_at = now
            setpoints = self.gate.setpoints(now)
            reading = self.backend.cycle(setpoints, max(step, 0.0))
            # The time the device has been given: wall time (times time_scale for a simulated
            # plant), or on /clock the plant's own, which falls behind wall time when the cycle
            # does.
            self._device_time += max(step, 0.0) * self.settings.values.time_scale
            self._handle(reading)
            if early:
                owed += max(step, 0.0)
                continue
            owed = 0.0
            with self._state_lock:
                self._cycle_times.append(now)
            next_cycle += period
            if now - next_cycle > period:
                # More than a period late: restart the schedule rather than burst to catch up;
                # a smaller lateness is absorbed, so the average rate stays the configured one.
                next_cycle = now

    def _handle(self, raw: Reading) -> None:
        reading, problems = check_reading(raw, self.device_max_pressure)
        if Condition.REGULATOR_FAULT in reading.conditions:
            problems = [p or 'the device reports a regulator fault' for p in problems]
        tracking = self.tracking.check(reading, self.gate.max_pressure, self._device_time)
        problems = [p or t for p, t in zip(problems, tracking, strict=True)]
        if problems != self.segment_problems:
            for index, problem in enumerate(problems):
                self.gate.inhibit(index, problem)
        with self._state_lock:
            self.conditions = reading.conditions
            for condition in reading.conditions:
                self.condition_counts[condition] += 1
            self.segment_problems = problems
        self._publish(reading)

    def _fault(self, message: str, details: str = '') -> None:
        self._vent_quietly()
        self._close_quietly()
        with self._state_lock:
            self.connected = False
            self.last_fault = message
            self.faults += 1
            self._fault_at = time.monotonic()
        self.get_logger().error(f'device fault, vented and reconnecting: {printable(message)}'
                                + (f'\n{details}' if details else ''),
                                throttle_duration_sec=1.0)
        self.diagnostics.publish()

    def _vent_quietly(self) -> None:
        self.gate.vent_all()
        try:
            self.backend.vent()
        except Exception as error:  # venting must not stop the fault path
            self.get_logger().error(f'vent failed: {type(error).__name__}: {error}')

    def _close_quietly(self) -> None:
        try:
            self.backend.close()
        except Exception as error:  # a close that fails leaves nothing to do
            self.get_logger().error(f'close failed: {type(error).__name__}: {error}')

    def _publish(self, reading: Reading) -> None:
        if self.clock_pub is not None:
            stamp = Time(nanoseconds=round(reading.stamp * 1e9)).to_msg()
            self.clock_pub.publish(ClockMsg(clock=stamp))
        else:
            stamp = self.get_clock().now().to_msg()
        for index, segment in enumerate(reading.segments):
            self.raw_pubs[index].publish(array_message(segment.counts, SENSOR_LABEL))
            self.pressure_pubs[index].publish(array_message(segment.pressures, ACTUATOR_LABEL))
            self.applied_pubs[index].publish(array_message(segment.applied, ACTUATOR_LABEL))
            if self.truth_pubs and segment.true_curvature is not None:
                self.truth_pubs[index].publish(curvature_message(
                    stamp, self.truth_frames[index], segment.true_curvature))

    # --- diagnostics --------------------------------------------------------------------------
    def cycle_rate(self) -> float:
        """Cycles per second over the last RATE_WINDOW s (or two periods, if longer)."""
        now = time.monotonic()
        window = max(RATE_WINDOW, 2.0 * self.period)
        with self._state_lock:
            while self._cycle_times and now - self._cycle_times[0] > window:
                self._cycle_times.popleft()
            return len(self._cycle_times) / window

    def _diagnose(self) -> list[Status]:
        now = time.monotonic()
        rate = self.cycle_rate()
        target = 1.0 / self.period
        with self._state_lock:
            connected, fault, fault_age = self.connected, self.last_fault, now - self._fault_at
            connected_for = now - self._connected_at
            conditions = self.conditions
            counts = {c.value: n for c, n in self.condition_counts.items()}
            problems = list(self.segment_problems)
            connections = self.reconnects
        device = Status(subject_name(self, self.names.label(DEVICE_SUBJECT)), self.backend.name)
        if not connected:
            device.report(Level.ERROR, f'device fault: {fault}' if fault else 'not connected')
        elif fault_age < FAULT_HOLD:
            device.report(Level.ERROR, f'device fault {fault_age:.1f} s ago, reconnected: {fault}')
        elif connected_for > RATE_WINDOW and rate < MIN_RATE_FRACTION * target:
            device.report(Level.ERROR, f'cycle rate {rate:.1f} Hz is below half the target '
                                       f'{target:.1f} Hz')
        if self.gate.estopped:
            device.report(Level.WARN, 'estop latched: all vented')
        for condition in sorted(conditions, key=lambda c: c.value):
            device.report(Level.WARN, f'device reports {condition.value.replace("_", " ")}')
        device.set(backend=self.backend.name, connected=connected, cycle_rate_hz=rate,
                   target_rate_hz=target, estopped=self.gate.estopped, connections=connections,
                   faults=self.faults, last_fault=fault, max_pressure_pa=self.gate.max_pressure,
                   device_max_pressure_pa=self.device_max_pressure,
                   command_timeout_s=self.gate.command_timeout, **counts)
        device.set(**dict(self.backend.counters()))
        statuses = [device]
        owners = self.gate.owners()
        for index, name in enumerate(self.segment_names):
            state = self.gate.segments[index]
            status = Status(subject_name(self, self.names.segment(name).label),
                            self.backend.name)
            if problems[index]:
                status.report(Level.ERROR, f'vented: {problems[index]}')
            if state.timed_out:
                status.report(Level.WARN, 'commands stopped: vented by the watchdog')
            if state.rejected and state.last_rejection:
                status.report(Level.WARN, state.last_rejection)
            status.set(owner=owners[index], accepted_commands=state.accepted,
                       rejected_commands=state.rejected, watchdog_timeouts=state.timeouts,
                       claim_lapses=state.lapses, inhibited=state.inhibited)
            statuses.append(status)
        return statuses

    # --- shutdown -------------------------------------------------------------------------------
    def shutdown(self) -> None:
        """Stop the device loop and vent every actuator before the node goes away."""
        self._stop.set()
        # The loop leaves within one device exchange (bounded by reply_timeout * max_missed).
        self._loop.join(timeout=5.0)
        self.gate.estop()
        self._vent_quietly()
        self._close_quietly()
        self._publish_owners()
        for publisher in self.owner_pubs:
            publisher.wait_for_all_acked(Duration(seconds=0.2))


def main() -> None:
    run(Driver, 'driver')


if __name__ == '__main__':
    main()
