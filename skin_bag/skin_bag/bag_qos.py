"""QoS profiles as a bag stores them (rosbag2 version 9) and as rclpy offers and requests them."""

from __future__ import annotations

from collections.abc import Sequence
from io import StringIO
from typing import TYPE_CHECKING

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2.metadata import dump_qos_v9
from ruamel.yaml import YAML

from skin_model.scheduling import NS_PER_S

if TYPE_CHECKING:
    from rosbags.rosbag2.metadata import QosDict


def _time(duration: Duration) -> QosTime:
    sec, nsec = divmod(int(duration.nanoseconds), NS_PER_S)
    return QosTime(sec, nsec)


def _duration(time: QosTime) -> Duration:
    return Duration(seconds=time.sec, nanoseconds=time.nsec)


def from_rclpy(profile: QoSProfile) -> Qos:
    """Return the bag's form of an rclpy QoS profile (the enums share rmw's numbers)."""
    return Qos(
        QosHistory(int(profile.history)),
        int(profile.depth),
        QosReliability(int(profile.reliability)),
        QosDurability(int(profile.durability)),
        _time(profile.deadline),
        _time(profile.lifespan),
        QosLiveliness(int(profile.liveliness)),
        _time(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


def to_rclpy(qos: Qos, min_depth: int = 1) -> QoSProfile:
    """Return an rclpy profile for a recorded one (policies the bag left UNKNOWN: defaults)."""
    profile = QoSProfile(depth=max(int(qos.depth), min_depth))
    if qos.history in (QosHistory.KEEP_LAST, QosHistory.KEEP_ALL):
        profile.history = HistoryPolicy(qos.history.value)
    if qos.reliability in (QosReliability.RELIABLE, QosReliability.BEST_EFFORT):
        profile.reliability = ReliabilityPolicy(qos.reliability.value)
    if qos.durability in (QosDurability.TRANSIENT_LOCAL, QosDurability.VOLATILE):
        profile.durability = DurabilityPolicy(qos.durability.value)
    if qos.liveliness in (QosLiveliness.AUTOMATIC, QosLiveliness.MANUAL_BY_TOPIC):
        profile.liveliness = LivelinessPolicy(qos.liveliness.value)
    # rmw's "infinite" (2^63 - 1 ns, written by rosbag2) and 0 both mean no limit.
    for name in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        time: QosTime = getattr(qos, name)
        if 0 < time.sec < 2**31:
            setattr(profile, name, _duration(time))
    return profile


#: Least history of a played topic that was not recorded transient local. A reader that matched
#: the player's writer late on its own side (discovery is not symmetric: the writer may see the
#: reader first, and --wait-for-subscribers stop waiting) is sent again what is still in the
#: writer's history, so the first messages of a play are lost only past this many (why:
#: docs/decisions.md#play-depth). A latched topic keeps at least LATCHED_PLAY_DEPTH: a late
#: subscriber gets its last few values, not a backlog.
PLAY_DEPTH = 100
LATCHED_PLAY_DEPTH = 10


def play_profile(recorded: Sequence[Qos]) -> QoSProfile:
    """Return the profile a player offers a topic with, from the profiles it was recorded with."""
    profile = (to_rclpy(recorded[0], min_depth=LATCHED_PLAY_DEPTH) if recorded
               else QoSProfile(depth=PLAY_DEPTH))
    if profile.durability != DurabilityPolicy.TRANSIENT_LOCAL:
        profile.depth = max(profile.depth, PLAY_DEPTH)
    return profile


def metadata_profiles(profiles: Sequence[Qos]) -> list[QosDict]:
    """Return ``offered_qos_profiles`` as metadata.yaml version 9 lists them."""
    return dump_qos_v9(list(profiles))


def channel_profiles(profiles: Sequence[Qos]) -> str:
    """Return ``offered_qos_profiles`` as an MCAP channel's metadata holds it (YAML text)."""
    if not profiles:
        return ''
    stream = StringIO()
    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    yaml.dump(metadata_profiles(profiles), stream)
    return stream.getvalue().strip()
