"""The driver node: owns the device, serves every segment's sensors and actuators safely."""

from __future__ import annotations

from collections.abc import Callable
import math
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import Trigger

from skin_driver.backend import Backend, DeviceError, Reading
from skin_driver.safety import CommandGate
from skin_model.config import ExperimentConfig, load_experiment
from skin_model.pressures import Pressures

BACKENDS = ('sim', 'serial', 'i2c')
SENSOR_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def make_backend(kind: str, experiment: ExperimentConfig, node: Node) -> Backend:
    """Build the backend named by the ``backend`` parameter from the node's other parameters."""
    seed = node.get_parameter('seed').value
    time_scale = node.get_parameter('time_scale').value
    if kind == 'sim':
        from skin_driver.sim_backend import SimBackend
        from skin_sim.plant import Plant

        return SimBackend(Plant.from_experiment(experiment, seed=seed), time_scale=time_scale)
    if kind == 'serial':
        from skin_driver.serial_backend import SerialBackend

        return SerialBackend(
            port=node.get_parameter('port').value,
            baudrate=node.get_parameter('baudrate').value,
            segment_count=len(experiment.segments),
            max_pressure=experiment.max_pressure,
        )
    from skin_driver.i2c_backend import I2cBackend

    bus = node.get_parameter('i2c_bus').value
    if bus == 'sim':
        # The register-level model of the regulators and sensor boards on a simulated stack.
        from skin_driver.sim_backend import PlantClock
        from skin_sim.i2c_devices import SimulatedI2cBus
        from skin_sim.plant import Plant

        plant = Plant.from_experiment(experiment, seed=seed)
        backend = I2cBackend(experiment, lambda: SimulatedI2cBus.for_experiment(plant, experiment),
                             experiment.max_pressure)
        return PlantClock(backend, plant, time_scale)
    from smbus2 import SMBus

    return I2cBackend(experiment, lambda: SMBus(bus), experiment.max_pressure)


class Driver(Node):
    def __init__(self, **kwargs: object) -> None:
        super().__init__('driver', **kwargs)
        read_only = {'read_only': True}
        self.declare_parameter('config', '', ParameterDescriptor(
            description='experiment YAML (robot, segments, skins); empty = packaged default',
            **read_only))
        self.declare_parameter('backend', 'sim', ParameterDescriptor(
            description='device backend: sim, serial or i2c', **read_only))
        self.declare_parameter('rate', 100.0, ParameterDescriptor(
            description='device cycle and sensors/raw publish rate, Hz',
            floating_point_range=[FloatingPointRange(from_value=1.0, to_value=1000.0)]))
        self.declare_parameter('max_pressure', 0.0, ParameterDescriptor(
            description='highest gauge pressure ever sent, Pa; 0 = the experiment file value '
                        '(default 25 psi = 172369 Pa); may only be lowered below it',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=700e3)]))
        self.declare_parameter('command_timeout', 0.0, ParameterDescriptor(
            description='vent a segment whose pressure/command stops for this long, s; '
                        '0 = the experiment file value (default 0.5 s)',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=10.0)]))
        self.declare_parameter('seed', 0, ParameterDescriptor(
            description='random seed of the simulated plant (sim backend, i2c_bus sim)',
            integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1)], **read_only))
        self.declare_parameter('time_scale', 1.0, ParameterDescriptor(
            description='simulated seconds per cycle period (sim): 1 = in step with ROS time',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=100.0)],
            **read_only))
        self.declare_parameter('port', '/dev/ttyACM0', ParameterDescriptor(
            description='serial port of the Arduino bridge (serial backend)', **read_only))
        self.declare_parameter('baudrate', 115200, ParameterDescriptor(
            description='serial baud rate, bit/s (serial backend)',
            integer_range=[IntegerRange(from_value=9600, to_value=4000000)], **read_only))
        self.declare_parameter('i2c_bus', '/dev/i2c-1', ParameterDescriptor(
            description='I2C bus device (i2c backend), or "sim" for the register-level model',
            **read_only))
        self.declare_parameter('reconnect_max', 2.0, ParameterDescriptor(
            description='longest wait between reconnection attempts, s (back-off doubles to it)',
            floating_point_range=[FloatingPointRange(from_value=0.05, to_value=60.0)]))

        kind = self.get_parameter('backend').value
        if kind not in BACKENDS:
            raise ValueError(
                f'parameter backend must be one of {", ".join(BACKENDS)}, got {kind!r}')
        self.experiment = load_experiment(self.get_parameter('config').value)
        self.robot = self.experiment.robot
        self.segment_names = [s.name for s in self.experiment.segments]
        max_pressure = self.get_parameter('max_pressure').value or self.experiment.max_pressure
        if max_pressure > self.experiment.max_pressure:
            raise ValueError(
                f"parameter max_pressure = {max_pressure:g} Pa exceeds the experiment file's "
                f'{self.experiment.max_pressure:g} Pa; it may only be lowered')
        timeout = self.get_parameter('command_timeout').value or self.experiment.command_timeout
        self.gate = CommandGate(len(self.segment_names), max_pressure, timeout)
        self.period = 1.0 / self.get_parameter('rate').value
        self.backend = make_backend(kind, self.experiment, self)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        ns = f'/{self.robot}'
        self.raw_pubs = [self.create_publisher(Float64MultiArray, f'{ns}/{s}/sensors/raw',
                                               SENSOR_QOS) for s in self.segment_names]
        self.pressure_pubs = [self.create_publisher(
            Float64MultiArray, f'{ns}/{s}/pressure/measured', SENSOR_QOS)
            for s in self.segment_names]
        # What actually reached the device after the safety gate: the record of what was actuated.
        self.applied_pubs = [self.create_publisher(
            Float64MultiArray, f'{ns}/{s}/pressure/applied', SENSOR_QOS)
            for s in self.segment_names]
        self.truth_pubs = [self.create_publisher(
            Vector3Stamped, f'{ns}/{s}/ground_truth/curvature', SENSOR_QOS)
            for s in self.segment_names] if kind == 'sim' else []
        for index, segment in enumerate(self.segment_names):
            self.create_subscription(Float64MultiArray, f'{ns}/{segment}/pressure/command',
                                     self._command_callback(index), COMMAND_QOS)
        self.create_service(Trigger, f'{ns}/estop', self._estop)
        self.create_service(Trigger, f'{ns}/reset', self._reset)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(1.0, self._publish_diagnostics)

        self._state_lock = threading.Lock()
        self.connected = False
        self.last_error = ''
        self.cycles = 0
        self.reconnects = 0
        self._cycle_times: list[float] = []
        self._stop = threading.Event()
        self._loop = threading.Thread(target=self._device_loop, name='device', daemon=True)
        self._loop.start()
        self.get_logger().info(
            f'{kind} backend, {len(self.segment_names)} segment(s) under {ns}, '
            f'{1.0 / self.period:g} Hz, max_pressure {max_pressure:g} Pa, '
            f'command_timeout {timeout:g} s')

    # --- parameters -------------------------------------------------------------------------
    def _on_set_parameters(self, params: list[rclpy.Parameter]) -> SetParametersResult:
        for param in params:
            if param.name == 'max_pressure':
                value = param.value or self.experiment.max_pressure
                if value > self.experiment.max_pressure:
                    return SetParametersResult(successful=False, reason=(
                        f"max_pressure {value:g} Pa exceeds the experiment file's "
                        f'{self.experiment.max_pressure:g} Pa (Pa, may only be lowered)'))
            if param.name == 'command_timeout' and param.value < 0.0:
                return SetParametersResult(successful=False,
                                           reason='command_timeout must be >= 0 s')
        for param in params:
            if param.name == 'max_pressure':
                self.gate.max_pressure = param.value or self.experiment.max_pressure
            elif param.name == 'command_timeout':
                self.gate.command_timeout = param.value or self.experiment.command_timeout
            elif param.name == 'rate':
                self.period = 1.0 / param.value
        return SetParametersResult(successful=True)

    # --- commands and services --------------------------------------------------------------
    def _command_callback(self, index: int) -> Callable[[Float64MultiArray], None]:
        name = self.segment_names[index]

        def callback(msg: Float64MultiArray) -> None:
            reason = self.gate.submit(index, list(msg.data), time.monotonic())
            if reason is not None:
                self.get_logger().warning(f'{name}: rejected command: {reason}',
                                          throttle_duration_sec=1.0)

        return callback

    def _estop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.gate.estop()
        self.get_logger().warning('estop: venting every actuator, latched until reset')
        response.success = True
        response.message = 'vented every actuator; latched until reset'
        return response

    def _reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        was = self.gate.estopped
        self.gate.reset()
        response.success = True
        response.message = 'estop released' if was else 'not estopped; nothing to reset'
        return response

    # --- device loop (its own thread: device I/O never blocks the executor) ----------------
    def _device_loop(self) -> None:
        backoff = 0.05
        next_cycle = time.monotonic()
        while not self._stop.is_set():
            if not self.connected:
                try:
                    self.backend.open()
                except DeviceError as error:
                    self._set_error(f'cannot open device: {error}')
                    self._stop.wait(backoff)
                    backoff = min(2.0 * backoff, self.get_parameter('reconnect_max').value)
                    continue
                with self._state_lock:
                    self.connected = True
                    self.reconnects += 1
                backoff = 0.05
                next_cycle = time.monotonic()
            period = self.period
            setpoints = self.gate.setpoints(time.monotonic())
            try:
                reading = self.backend.cycle(setpoints, period)
            except DeviceError as error:
                self._device_fault(str(error))
                continue
            try:
                self._publish(reading, setpoints)
            except Exception:
                if not self.context.ok():
                    break  # SIGINT shut the context down under this thread: the node is ending
                raise
            now = time.monotonic()
            with self._state_lock:
                self.cycles += 1
                self._cycle_times.append(now)
            next_cycle += period
            if now - next_cycle > period:
                # More than a period late: restart the schedule rather than burst to catch up;
                # a smaller lateness is absorbed, so the average rate stays the configured one.
                next_cycle = now
            self._stop.wait(max(0.0, next_cycle - now))

    def _device_fault(self, message: str) -> None:
        self.gate.vent_all()
        self.backend.vent()
        self.backend.close()
        with self._state_lock:
            self.connected = False
        self._set_error(f'device fault: {message}')
        self.get_logger().error(f'device fault, vented and reconnecting: {message}',
                                throttle_duration_sec=1.0)

    def _set_error(self, message: str) -> None:
        with self._state_lock:
            self.last_error = message

    def _publish(self, reading: Reading, setpoints: list[Pressures]) -> None:
        stamp = self.get_clock().now().to_msg()
        for index, segment in enumerate(reading.segments):
            self.raw_pubs[index].publish(_array(segment.counts, 'sensor'))
            self.pressure_pubs[index].publish(_array(segment.pressures, 'actuator'))
            self.applied_pubs[index].publish(_array(setpoints[index], 'actuator'))
            if self.truth_pubs and segment.true_curvature is not None:
                truth = Vector3Stamped()
                truth.header.stamp = stamp
                truth.header.frame_id = f'{self.robot}/{self.segment_names[index]}/base'
                truth.vector.x, truth.vector.y = segment.true_curvature
                self.truth_pubs[index].publish(truth)

    # --- diagnostics --------------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        with self._state_lock:
            recent = [t for t in self._cycle_times if now - t <= 2.0]
            self._cycle_times = recent
            connected, error = self.connected, self.last_error
        rate = (len(recent) - 1) / (recent[-1] - recent[0]) if len(recent) > 2 else 0.0
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        device = DiagnosticStatus(name=f'{self.get_name()}: device', hardware_id=self.backend.name)
        if not connected:
            device.level, device.message = DiagnosticStatus.ERROR, error or 'not connected'
        elif self.gate.estopped:
            device.level, device.message = DiagnosticStatus.WARN, 'estop latched: all vented'
        else:
            device.level, device.message = DiagnosticStatus.OK, 'connected'
        values = {'backend': self.backend.name, 'connected': str(connected),
                  'cycle_rate_hz': f'{rate:.1f}', 'target_rate_hz': f'{1.0 / self.period:.1f}',
                  'estopped': str(self.gate.estopped), 'connections': str(self.reconnects),
                  'max_pressure_pa': f'{self.gate.max_pressure:.0f}'}
        values.update({k: str(v) for k, v in self.backend.counters().items()})
        device.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        array.status.append(device)
        for index, name in enumerate(self.segment_names):
            state = self.gate.segments[index]
            status = DiagnosticStatus(name=f'{self.get_name()}: {name}',
                                      hardware_id=self.backend.name)
            if state.timed_out:
                status.level = DiagnosticStatus.WARN
                status.message = 'commands stopped: vented by the watchdog'
            elif state.rejected and state.last_rejection:
                status.level, status.message = DiagnosticStatus.WARN, state.last_rejection
            else:
                status.level, status.message = DiagnosticStatus.OK, 'ok'
            status.values = [KeyValue(key=k, value=str(v)) for k, v in (
                ('accepted_commands', state.accepted), ('rejected_commands', state.rejected),
                ('watchdog_timeouts', state.timeouts))]
            array.status.append(status)
        self.diag_pub.publish(array)

    # --- shutdown -------------------------------------------------------------------------------
    def shutdown(self) -> None:
        """Stop the device loop and vent every actuator before the node goes away."""
        self._stop.set()
        self._loop.join(timeout=5.0)
        self.gate.estop()
        self.backend.vent()
        self.backend.close()


def _array(values: tuple[float, ...], label: str) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim.append(MultiArrayDimension(label=label, size=len(values), stride=len(values)))
    msg.data = [float(v) if math.isfinite(v) else math.nan for v in values]
    return msg


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    node = None
    try:
        node = Driver()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as error:
        # A bad parameter or configuration file: say which and stop, nothing was actuated.
        rclpy.logging.get_logger('driver').fatal(str(error))
        raise SystemExit(2) from None
    finally:
        if node is not None:
            node.shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
