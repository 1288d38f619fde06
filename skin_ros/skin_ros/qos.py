"""The QoS profiles of docs/design.md §3, chosen once per kind of topic."""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

#: sensors/raw, sensors/length, pressure/measured, pressure/applied, curvature, ground truth:
#: every sample matters to filters, settle detection and bags, so delivery is reliable.
STREAM_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE
)
#: pressure/command, curvature/reference: reliable, and deep enough to ride out a late executor.
COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE
)
#: Writer history of the stream and command publishers, samples: five seconds at 100 Hz. A reliable
#: KEEP_LAST writer can send again only what its history still holds, so a reader the machine
#: starved for longer than that (a recorder on two loaded cores: its socket overflows) would lose
#: the rest for good. Subscribers keep the depth of their own profile: no controller ever works
#: through a backlog. Why: docs/decisions.md#publisher-depth
PUBLISHER_DEPTH = 500
#: What the publishers of STREAM_QOS and COMMAND_QOS topics offer: the same, PUBLISHER_DEPTH deep.
STREAM_PUBLISHER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=PUBLISHER_DEPTH, reliability=ReliabilityPolicy.RELIABLE
)
COMMAND_PUBLISHER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=PUBLISHER_DEPTH, reliability=ReliabilityPolicy.RELIABLE
)
#: geometry, model, actuation/owner: the last value is the state, and late joiners get it at once.
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: How soon a reader of actuation/owner learns that the driver writing it is gone (killed, hung),
#: s: twice the default command_timeout, so a driver stalled shorter than its own watchdog is not
#: taken for dead, and far shorter than a driver takes to start again.
OWNER_LEASE = 1.0
#: actuation/owner: latched, and the driver's liveliness is leased. A node holding a claim learns
#: from a lost lease that the driver that granted it is gone (or its executor stuck), before a new
#: driver (which knows nothing of the old claims) could take its commands. The writer asserts its
#: liveliness by hand (``Publisher.assert_liveliness``, well within OWNER_LEASE): Fast DDS lets an
#: automatic lease lapse between a writer and a reader of one participant (nodes of one Context).
#: Readers with LATCHED_QOS stay compatible.
OWNER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    liveliness=LivelinessPolicy.MANUAL_BY_TOPIC,
    liveliness_lease_duration=Duration(seconds=OWNER_LEASE),
)
#: /diagnostics, as diagnostic_aggregator and rqt_robot_monitor subscribe to it.
DIAGNOSTICS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE
)
#: /clock from the sim backend or a played bag: reliable, so a recorder keeps every tick; rclpy's
#: time source subscribes best effort, which a reliable publisher serves.
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE
)


def serving_profile(offered: Sequence[QoSProfile], depth: int) -> QoSProfile:
    """
    Return a profile that every offered one serves (rosbag2's rule): a recorder's, a bridge's.

    Reliable when every publisher is reliable (a best effort publisher serves no reliable
    subscriber), transient local when every publisher is (latched topics keep their last value),
    keep last ``depth`` deep so a slow moment does not lose a burst.
    """
    reliable = bool(offered) and all(
        p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )
