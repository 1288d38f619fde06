"""The viz node's live Foxglove server: the robot's topics as ros2msg/CDR channels, on demand."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from queue import Empty, SimpleQueue

import foxglove
from foxglove import Channel, Context, Schema
from foxglove.websocket import ChannelView, Client, ServerListener, WebSocketServer
from rclpy.node import Node
from rclpy.subscription import Subscription

from skin_ros.definitions import DefinitionError, message_class, TypeLibrary
from skin_ros.qos import serving_profile

#: ros2msg schemas and CDR payloads: what foxglove_bridge serves, so Foxglove's panels and
#: @foxglove/rosmsg2-serialization decode them as they decode a ROS 2 bag.
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
#: Subscription depth of a bridged topic: a WebSocket client that falls behind loses messages in
#: the server's own backlog, never in a queue that grows here.
DEPTH = 10


@dataclass
class Bridged:
    """One topic offered to Foxglove clients, subscribed only while a client takes it."""

    topic: str
    msgtype: str
    channel: Channel
    clients: int = 0
    subscription: Subscription | None = None
    forwarded: int = 0


class Listener(ServerListener):
    """
    The WebSocket server's callbacks, on the SDK's thread.

    They only queue the request and wake the executor: subscriptions are made and destroyed on
    the node's own thread, as rclpy expects.
    """

    def __init__(self, requests: SimpleQueue[tuple[int, int]], wake: Callable[[], None]) -> None:
        self.requests = requests
        self.wake = wake

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self.requests.put((channel.id, 1))
        self.wake()

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        self.requests.put((channel.id, -1))
        self.wake()


class FoxgloveServer:
    """
    Serves the live graph over the Foxglove WebSocket protocol (foxglove-sdk).

    Every topic under ``prefixes`` whose type is installed is advertised with its ros2msg schema,
    found once a second in the ROS graph; a topic is subscribed (raw, with a profile every
    publisher serves) only while at least one client takes it, and its CDR bytes go out as they
    came, so an idle server costs a graph query a second and nothing per message.
    """

    def __init__(self, node: Node, prefixes: Sequence[str], address: str, port: int,
                 name: str) -> None:
        self.node = node
        self.prefixes = tuple(prefixes)
        self.library = TypeLibrary()
        self.context = Context()
        self.topics: dict[str, Bridged] = {}
        self._by_channel: dict[int, Bridged] = {}
        #: Topics whose type is not installed here, by topic: (type, why). Not offered, said on
        #: /diagnostics, and not looked up again each second while their type stays the same.
        self.unknown: dict[str, tuple[str, str]] = {}
        self._requests: SimpleQueue[tuple[int, int]] = SimpleQueue()
        self._wake = node.create_guard_condition(self._serve_requests)
        # A port taken or an address not on this machine raises here: the node stops loudly.
        self.server: WebSocketServer = foxglove.start_server(
            name=name, host=address, port=port, context=self.context,
            server_listener=Listener(self._requests, self._wake.trigger))
        self.port = self.server.port
        self.discover()
        self._timer = node.create_timer(1.0, self.discover)

    def _offered(self, topic: str) -> bool:
        return any(topic == p or topic.startswith(p.rstrip('/') + '/') for p in self.prefixes)

    def discover(self) -> None:
        """Advertise the topics that appeared (or changed type) since the last look."""
        for topic, types in self.node.get_topic_names_and_types():
            if not self._offered(topic) or len(types) != 1:
                continue
            msgtype = types[0]
            if self.unknown.get(topic, ('',))[0] == msgtype:
                continue
            known = self.topics.get(topic)
            if known is not None and known.msgtype == msgtype:
                self._subscribe_pending(known)
                continue
            if known is not None:
                self._close(known)
            try:
                definition = self.library.definition(msgtype)
            except DefinitionError as error:
                self.unknown[topic] = (msgtype, str(error))
                continue
            self.unknown.pop(topic, None)
            channel = Channel(topic, schema=Schema(name=msgtype, encoding=SCHEMA_ENCODING,
                                                   data=definition.encode()),
                              message_encoding=MESSAGE_ENCODING, context=self.context)
            bridged = Bridged(topic, msgtype, channel)
            self.topics[topic] = bridged
            self._by_channel[channel.id()] = bridged

    def _serve_requests(self) -> None:
        while True:
            try:
                channel_id, change = self._requests.get_nowait()
            except Empty:
                return
            bridged = self._by_channel.get(channel_id)
            if bridged is None:
                continue  # a channel closed since the client asked
            bridged.clients = max(0, bridged.clients + change)
            if bridged.clients == 0 and bridged.subscription is not None:
                self.node.destroy_subscription(bridged.subscription)
                bridged.subscription = None
            self._subscribe_pending(bridged)

    def _subscribe_pending(self, bridged: Bridged) -> None:
        if bridged.clients == 0 or bridged.subscription is not None:
            return
        offered = [info.qos_profile
                   for info in self.node.get_publishers_info_by_topic(bridged.topic)]
        if not offered:
            # Wait for a publisher: its profile decides reliable or latched (a latched geometry
            # taken best effort and volatile would never arrive); the next look tries again.
            return
        channel = bridged.channel
        clock = self.node.get_clock()

        def forward(data: bytes) -> None:
            channel.log(data, log_time=clock.now().nanoseconds)
            bridged.forwarded += 1

        bridged.subscription = self.node.create_subscription(
            message_class(bridged.msgtype), bridged.topic, forward,
            serving_profile(offered, DEPTH), raw=True)

    def _close(self, bridged: Bridged) -> None:
        if bridged.subscription is not None:
            self.node.destroy_subscription(bridged.subscription)
        self._by_channel.pop(bridged.channel.id(), None)
        self.topics.pop(bridged.topic, None)
        bridged.channel.close()

    @property
    def subscribed(self) -> list[str]:
        return sorted(t for t, b in self.topics.items() if b.subscription is not None)

    def close(self) -> None:
        self.server.stop()
