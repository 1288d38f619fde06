"""
The one runner of every executable: init, spin, and a clean, venting shutdown whatever happens.

rclpy's own SIGINT handler would shut the context down before ``finally`` runs, and a node that
must vent on the way out could no longer publish. Raising KeyboardInterrupt from a signal handler
is no better: it lands wherever the main thread is, inside rclpy's message conversion or inside a
shutdown that is joining a device thread, and a second Ctrl-C would then cut the vent short. So
SIGINT and SIGTERM only set a flag (``skin_ros.signals``), however often they arrive, from the
moment the executable's entry point starts, and the executor spins so that the flag is
seen promptly (a signal's wake-up pipe, ``skin_ros.signals.on_signal``, and ``SkinNode.fail``
trigger a guard condition that ends the wait at once; the wait itself is only a backstop), and
the node's ``shutdown`` (the vent hook) always runs while its context is still up.

Exit codes: 0 after SIGINT, SIGTERM or an external shutdown; 2 when the node refused its
configuration or parameters (nothing was started, so nothing was actuated); 1 when it failed while
running (an exception out of a callback, or ``SkinNode.fail``), after the vent hook ran.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable, Sequence
import functools
import threading
import traceback
from typing import Any, ParamSpec, TypeVar

from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.callback_groups import CallbackGroup
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from rosgraph_msgs.msg import Clock

from skin_model.config import ConfigError
from skin_ros.diagnostics import Refusals
from skin_ros.gate import Gate, take_queued
from skin_ros.names import CLOCK
from skin_ros.parameter_spec import ParameterError
from skin_ros.signals import catch_stop_signals, on_signal

#: Errors a node's constructor raises for a bad experiment file or parameter value.
CONFIGURATION_ERRORS = (ConfigError, ParameterError, ParameterException, ValueError)
EXIT_FAILED = 1
EXIT_CONFIGURATION = 2
#: s the executor waits for work when stop signals wake it (on_signal): a backstop only.
IDLE_WAIT = 1.0
#: s it waits where they cannot (no wake-up pipe): how soon a stop or a failure is seen.
POLL_WAIT = 0.1
_P = ParamSpec('_P')
_T = TypeVar('_T')


class SkinNode(Node):
    """
    A node of the stack: ``run`` calls ``shutdown`` on the way out and watches ``failure``.

    ``shutdown`` is the vent hook: a node that commands actuators vents and releases them there. A
    node thread that cannot go on calls ``fail``; the runner then stops the node loudly (exit 1)
    after the vent hook, rather than letting the thread end unseen.

    ``refusals`` names every refused input in the log and on /diagnostics. A parameter value set
    at run time and refused, by rclpy's descriptor checks (type, read-only) or by the node's
    ParameterTable, is one of them, and its reason always names the parameter.
    """

    #: Take /clock only while working (``idle_gate`` open): a node that waits for a goal or an
    #: enable, on use_sim_time, would otherwise wake for every /clock the simulator publishes
    #: (100 Hz), which costs an idle learner or a disabled controller 7-9 % of a core.
    GATE_CLOCK_WHILE_IDLE = False

    def __init__(self, node_name: str, **kwargs: object) -> None:
        super().__init__(node_name, **kwargs)  # type: ignore[arg-type]
        self._failure_lock = threading.Lock()
        self._failure: str | None = None
        #: Triggered by ``fail`` and by a stop signal: the runner's executor wakes for it, so it
        #: need not wake 10 times a second to look (an idle node then sleeps until work comes).
        self.wake = self.create_guard_condition(lambda: None)
        self.refusals = Refusals(self)

    def create_publisher(
        self, msg_type: Any, topic: str, qos_profile: QoSProfile | int, *,
        callback_group: CallbackGroup | None = None,
        event_callbacks: PublisherEventCallbacks | None = None,
        qos_overriding_options: QoSOverridingOptions | None = None,
        publisher_class: type[Publisher] = Publisher,
    ) -> Publisher:
        """
        rclpy's, without its default QoS-event handlers unless ``event_callbacks`` are given.

        rclpy gives every publisher two handlers (incompatible QoS, incompatible type) that log a
        warning, each a waitable its executor walks in Python on every wake-up (why:
        docs/decisions.md#publisher-event-handlers). The subscribing side reports both
        incompatibilities (our subscriptions keep rclpy's defaults, as do other tools' nodes), so
        nothing goes unsaid.
        """
        if event_callbacks is None:
            event_callbacks = PublisherEventCallbacks(use_default_callbacks=False)
        return super().create_publisher(
            msg_type, topic, qos_profile, callback_group=callback_group,
            event_callbacks=event_callbacks, qos_overriding_options=qos_overriding_options,
            publisher_class=publisher_class)

    def create_subscription(
        self, msg_type: Any, topic: str, callback: Callable[..., Any],
        qos_profile: QoSProfile | int, *, callback_group: CallbackGroup | None = None,
        event_callbacks: SubscriptionEventCallbacks | None = None,
        qos_overriding_options: QoSOverridingOptions | None = None, raw: bool = False,
    ) -> Subscription:
        """
        rclpy's, without its default QoS-event handlers unless ``event_callbacks`` are given.

        They are two waitables per subscription that the executor walks in Python on every
        wake-up, about a tenth of a composed segment's CPU at 100 Hz (why:
        docs/decisions.md#subscription-event-handlers). What they would log, a publisher this
        subscription cannot match (incompatible QoS or type), the node's diagnostics say instead
        (skin_ros.diagnostics.Unmatched), as a refused input.
        """
        if event_callbacks is None:
            event_callbacks = SubscriptionEventCallbacks(use_default_callbacks=False)
        clock = (self.GATE_CLOCK_WHILE_IDLE and callback_group is None and msg_type is Clock
                 and topic == CLOCK)
        if clock:
            # rclpy's TimeSource (made in Node.__init__, before this node's own attributes) and
            # SampleTime both subscribe here: while idle, DDS keeps their newest /clock.
            callback_group = self.idle_gate
        return super().create_subscription(
            msg_type, topic, callback, qos_profile, callback_group=callback_group,
            event_callbacks=event_callbacks, qos_overriding_options=qos_overriding_options,
            raw=raw)

    @property
    def idle_gate(self) -> Gate:
        """The callback group of what the node takes only while working; closed while idle."""
        gate = self.__dict__.get('_idle_gate')
        if gate is None:
            gate = self.__dict__['_idle_gate'] = Gate()
        return gate

    def refresh_clock(self) -> None:
        """
        Bring the ROS clock up to the newest /clock while ``idle_gate`` is closed (a no-op else).

        Called before anything reads the time while idle (readiness, /diagnostics): the clock
        then says what it would have said had every /clock been taken.
        """
        # rclpy's TimeSource holds its subscription only while use_sim_time is set.
        source = self._time_source
        subscription = source._clock_sub
        if subscription is None or self.idle_gate.is_open:
            return
        for msg, _ in take_queued(subscription):
            source.clock_callback(msg)

    def set_parameters(self, parameter_list: list[Parameter]) -> list[SetParametersResult]:
        """Set each parameter in turn (rclpy's), naming and reporting every refusal."""
        return [self.set_parameters_atomically([parameter]) for parameter in parameter_list]

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> SetParametersResult:
        """Set the parameters all at once (rclpy's, also for the parameter services); see above."""
        result: SetParametersResult = super().set_parameters_atomically(parameter_list)
        if not result.successful:
            names = [parameter.name for parameter in parameter_list]
            if not any(result.reason.startswith(name) or f' {name}' in result.reason
                       for name in names):
                # rclpy's type check says "Wrong parameter type, expected ..." and no name.
                result.reason = f'{", ".join(names)}: {result.reason}'
            self.refusals.refuse('parameter', result.reason)
        return result

    @property
    def failure(self) -> str | None:
        with self._failure_lock:
            return self._failure

    def fail(self, reason: str) -> None:
        """Ask the runner to stop this node with ``reason`` (thread-safe; the first one stays)."""
        with self._failure_lock:
            if self._failure is None:
                self._failure = reason
        try:
            self.wake.trigger()
        except Exception:  # destroyed: the runner is already stopping it
            pass

    def fail_on_exception(
        self, what: str, callback: Callable[_P, Awaitable[_T]]
    ) -> Callable[_P, Awaitable[_T]]:
        """
        Return coroutine ``callback`` made to ``fail`` this node when it raises.

        For the callbacks whose exceptions rclpy catches itself: an action server's execute
        callback only logs, aborts the goal, and leaves the node running as if nothing had
        happened, holding whatever the goal had taken. Every other callback's exception ends the
        node through the runner; these must too. The exception is raised on, for rclpy's abort.
        """
        @functools.wraps(callback)
        async def guarded(*args: _P.args, **kwargs: _P.kwargs) -> _T:
            try:
                return await callback(*args, **kwargs)
            except Exception as error:
                self.fail(f'{what} raised {type(error).__name__}: {error}\n'
                          f'{traceback.format_exc()}')
                raise

        return guarded

    def shutdown(self) -> None:
        """Vent hook, called once before the node is destroyed; override to vent and release."""

    def get_logger(self) -> RcutilsLogger:
        """Return the node's logger (rclpy leaves this one unannotated)."""
        logger: RcutilsLogger = super().get_logger()  # type: ignore[no-untyped-call]
        return logger


def run(factory: Callable[[], Node], name: str, args: list[str] | None = None) -> None:
    """Run the node ``factory`` builds as a ROS 2 executable; exits the process on failure."""
    run_nodes([factory], name, args)


def run_nodes(factories: Sequence[Callable[[], Node]], name: str,
              args: list[str] | None = None) -> None:
    """
    Run the nodes ``factories`` build in one process, on one executor (a container's).

    As ``run`` does for one: the first failure of any stops them all, loudly (exit 1), and every
    node's vent hook runs on the way out, whatever stopped them; a node refusing its
    configuration stops the others before anything runs (exit 2).
    """
    stop = catch_stop_signals()
    if stop.is_set():
        return  # stopped while the executable was still importing: nothing was started
    logger = rclpy.logging.get_logger(name)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as error:
        # rcl's own error (RCLError) on malformed --ros-args, e.g. a parameter override it cannot
        # parse: nothing was started.
        logger.fatal(f'not started: {error}')
        raise SystemExit(EXIT_CONFIGURATION) from None
    code = 0
    nodes: list[Node] = []
    try:
        try:
            for factory in factories:
                nodes.append(factory())
        except CONFIGURATION_ERRORS as error:
            logger.fatal(f'not started: {error}')
            code = EXIT_CONFIGURATION
            return
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        # A stop signal and a failure wake the executor (SkinNode.wake): the wait is a backstop.
        first = nodes[0]
        wake = first.wake if isinstance(first, SkinNode) else first.create_guard_condition(
            lambda: None)
        timeout = IDLE_WAIT if on_signal(wake.trigger) else POLL_WAIT
        skin_nodes = [n for n in nodes if isinstance(n, SkinNode)]
        while not stop.is_set() and rclpy.ok():
            # The same timeout every call: rclpy keeps its ready-callback iterator only while
            # spin_once's arguments do not change.
            executor.spin_once(timeout_sec=timeout)
            failed = next((n for n in skin_nodes if n.failure is not None), None)
            if failed is not None:
                who = '' if len(nodes) == 1 else f'{failed.get_fully_qualified_name()}: '
                logger.fatal(f'stopping: {who}{failed.failure}')
                code = EXIT_FAILED
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as error:
        logger.fatal(
            f'stopping on an unexpected {type(error).__name__}: {error}\n{traceback.format_exc()}'
        )
        code = EXIT_FAILED
    finally:
        # Every node's vent hook, the last started first (a controller before its estimator).
        for node in reversed(nodes):
            code = _close(node) or code
        rclpy.try_shutdown()
        if code:
            raise SystemExit(code)


def _close(node: Node) -> int:
    """Run the vent hook and destroy the node; return EXIT_FAILED if the hook itself failed."""
    code = 0
    shutdown = getattr(node, 'shutdown', None)
    if shutdown is not None:
        try:
            shutdown()
        except Exception as error:
            rclpy.logging.get_logger(node.get_name()).error(
                f'shutdown failed: {type(error).__name__}: {error}\n{traceback.format_exc()}'
            )
            code = EXIT_FAILED
    node.destroy_node()
    return code
