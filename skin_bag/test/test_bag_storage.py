"""Tier 1: bags of skin_bag.storage read with rosbags and mcap; info, recover and errors."""

from __future__ import annotations

from pathlib import Path
import shutil

from builtin_interfaces.msg import Time
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
from ruamel.yaml import YAML
from std_msgs.msg import Float64MultiArray

from skin_bag.bag_qos import (
    from_rclpy,
    LATCHED_PLAY_DEPTH,
    PLAY_DEPTH,
    play_profile,
    to_rclpy,
)
from skin_bag.info import describe
from skin_bag.reader import BagError, open_bag
from skin_bag.recover import recover
from skin_bag.selection import TopicSelection
from skin_bag.storage import BagWriteError, BagWriter
from skin_interfaces.msg import SegmentModel
from skin_ros.definitions import DefinitionError, SEPARATOR, TypeLibrary
from skin_ros.messages import curvature_message
from skin_ros.names import CLOCK, SegmentNames
from skin_ros.qos import serving_profile

VECTOR = 'geometry_msgs/msg/Vector3Stamped'
ARRAY = 'std_msgs/msg/Float64MultiArray'
MODEL = 'skin_interfaces/msg/SegmentModel'
STREAM = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
SEG = SegmentNames('skin', 'seg0')


def vector(i: int) -> bytes:
    sec, nanosec = divmod(i * 10_000_000, 1_000_000_000)
    return serialize_message(curvature_message(Time(sec=sec, nanosec=nanosec), SEG.frame,
                                               (0.01 * i, -0.02 * i)))


def array(i: int) -> bytes:
    return serialize_message(Float64MultiArray(data=[float(i), 2.0 * i, 3.0, 4.0]))


def write_session(directory: Path, count: int = 300, flush_every: int = 0,
                  close: bool = True) -> BagWriter:
    """Write ``count`` curvature and raw messages at 100 Hz and one model (times from 1 s)."""
    writer = BagWriter(directory)
    kappa = writer.add_topic(SEG.curvature, VECTOR, [from_rclpy(STREAM)])
    raw = writer.add_topic(SEG.sensors_raw, ARRAY, [from_rclpy(STREAM)])
    model = writer.add_topic(SEG.model, MODEL, [from_rclpy(LATCHED)])
    writer.write(model, serialize_message(SegmentModel(radius=0.0175, length=0.1)),
                 1_000_000_000, 999_000_000)
    for i in range(count):
        t = 1_000_000_000 + i * 10_000_000
        writer.write(raw, array(i), t + 1000, t, sequence=i + 1)
        writer.write(kappa, vector(i), t + 2000, t + 1500, sequence=i + 1)
        if flush_every and (i + 1) % flush_every == 0:
            writer.flush()
    if close:
        writer.close({'skin_bag.drops': '0'})
    return writer


def test_a_bag_reads_with_rosbags_from_its_own_definitions(tmp_path):
    bag_dir = tmp_path / 'session'
    write_session(bag_dir)
    metadata = YAML(typ='safe').load((bag_dir / 'metadata.yaml').read_text())
    info = metadata['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    stated = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert stated == {SEG.curvature: 300, SEG.sensors_raw: 300, SEG.model: 1}
    with Reader(bag_dir) as reader:
        # A typestore from nothing but the bag's schemas: the bag reads without this workspace.
        store = get_typestore(Stores.EMPTY)
        for connection in reader.connections:
            assert connection.msgdef.format.name == 'MSG'
            types = {}
            for index, part in enumerate(connection.msgdef.data.split(SEPARATOR)):
                if index == 0:
                    types.update(get_types_from_msg(part, connection.msgtype))
                else:
                    head, _, text = part.partition('\n')
                    name = head.removeprefix('MSG: ')
                    package, short = name.split('/')
                    types.update(get_types_from_msg(text, f'{package}/msg/{short}'))
            store.register(types)
        counts: dict[str, int] = {}
        xs = []
        for connection, _, data in reader.messages():
            msg = store.deserialize_cdr(data, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            if connection.topic == SEG.curvature:
                xs.append(msg.vector.x)
        assert counts == stated
        assert xs == pytest.approx([0.01 * i for i in range(300)])
        profiles = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert profiles[SEG.model][0].durability.name == 'TRANSIENT_LOCAL'
    assert profiles[SEG.curvature][0].reliability.name == 'BEST_EFFORT'


def test_a_bag_reads_with_mcap_ros2_support_and_keeps_both_times(tmp_path):
    bag_dir = tmp_path / 'session'
    write_session(bag_dir, count=50)
    with (bag_dir / 'session_0.mcap').open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == 'ros2'
        summary = reader.get_summary()
        assert summary is not None
        assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
        assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
        assert all('offered_qos_profiles' in c.metadata and
                   c.metadata['topic_type_hash'].startswith('RIHS01_')
                   for c in summary.channels.values())
        seen = 0
        for _, channel, message, decoded in reader.iter_decoded_messages():
            if channel.topic == SEG.curvature:
                i = seen
                assert decoded.vector.y == pytest.approx(-0.02 * i)
                assert message.log_time - message.publish_time == 500
                seen += 1
        assert seen == 50


def test_open_bag_and_info_state_what_the_bag_holds(tmp_path):
    bag_dir = tmp_path / 'session'
    write_session(bag_dir, count=101)
    bag = open_bag(bag_dir)
    assert bag.storage == 'mcap' and bag.compression == 'zstd'
    assert bag.count == 203
    assert bag.start == 1_000_000_000 and bag.end == 2_000_002_000
    assert [m.log_time for m in bag.messages()] == sorted(m.log_time for m in bag.messages())
    text = describe(bag)
    assert 'Duration:          1.000002000s' in text
    assert 'Messages:          203' in text
    assert (f'Topic: {SEG.curvature}   | Type: geometry_msgs/msg/Vector3Stamped | '
            'Count: 101 | Serialization Format: cdr') in text
    assert 'Drops:             0' in text
    # The bare MCAP file opens too (ros2 bag info accepts both).
    assert open_bag(bag_dir / 'session_0.mcap').count == 203
    with pytest.raises(BagError, match="no topic '/nope'"):
        list(bag.messages(['/nope']))


def test_info_reads_a_sqlite3_bag_written_by_rosbags(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = get_typestore(Stores.ROS2_JAZZY)
    path = tmp_path / 'other'
    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        connection = writer.add_connection('/chatter', 'std_msgs/msg/String', typestore=store)
        for i in range(5):
            msg = store.types['std_msgs/msg/String'](data=f'hello {i}')
            writer.write(connection, 10 + i, store.serialize_cdr(msg, 'std_msgs/msg/String'))
    bag = open_bag(path)
    assert bag.storage == 'sqlite3' and bag.count == 5
    assert 'Topic: /chatter | Type: std_msgs/msg/String | Count: 5' in describe(bag)
    assert [m.data for m in bag.messages()] == [
        store.serialize_cdr(store.types['std_msgs/msg/String'](data=f'hello {i}'),
                            'std_msgs/msg/String').tobytes() for i in range(5)]


def test_damaged_bags_are_refused_naming_the_file(tmp_path):
    bag_dir = tmp_path / 'session'
    write_session(bag_dir, count=200)
    mcap_file = bag_dir / 'session_0.mcap'
    data = mcap_file.read_bytes()

    truncated = tmp_path / 'truncated'
    shutil.copytree(bag_dir, truncated)
    (truncated / 'session_0.mcap').write_bytes(data[:len(data) // 2])
    with pytest.raises(BagError, match=r'truncated.*session_0\.mcap|session_0\.mcap'):
        open_bag(truncated)

    corrupted = tmp_path / 'corrupted'
    shutil.copytree(bag_dir, corrupted)
    flipped = bytearray(data)
    middle = len(flipped) // 3
    flipped[middle:middle + 64] = bytes(64)
    (corrupted / 'session_0.mcap').write_bytes(bytes(flipped))
    with pytest.raises(BagError, match='session_0.mcap'):
        bag = open_bag(corrupted)
        list(bag.messages())

    empty = tmp_path / 'empty'
    empty.mkdir()
    (empty / 'empty_0.mcap').write_bytes(b'')
    with pytest.raises(BagError, match='no metadata.yaml'):
        open_bag(empty)
    with pytest.raises(BagError, match='empty file'):
        open_bag(empty / 'empty_0.mcap')
    with pytest.raises(BagError, match='no such bag'):
        open_bag(tmp_path / 'missing')
    (tmp_path / 'notes.txt').write_text('hello')
    with pytest.raises(BagError, match='not a bag'):
        open_bag(tmp_path / 'notes.txt')


def test_recover_keeps_every_flushed_message_of_a_killed_recorder(tmp_path):
    bag_dir = tmp_path / 'killed'
    writer = write_session(bag_dir, count=250, flush_every=100, close=False)
    # What a SIGKILL leaves: the bytes handed to the OS so far, no summary, no metadata.yaml,
    # and the chunk in progress (messages 200..249) lost with the process.
    data = (bag_dir / 'killed_0.mcap').read_bytes()
    _ = writer
    shutil.rmtree(bag_dir)
    bag_dir.mkdir()
    (bag_dir / 'killed_0.mcap').write_bytes(data + b'\x05\x00\x00')  # and half a record
    with pytest.raises(BagError, match='recover'):
        open_bag(bag_dir)
    result = recover(bag_dir)
    assert result.rewritten and result.kept == 1 + 2 * 200
    assert 'kept 401 messages on 3 topics' in result.describe()
    bag = open_bag(bag_dir)
    assert bag.count == 401
    kappa = list(bag.messages([SEG.curvature]))
    assert [m.sequence for m in kappa] == list(range(1, 201))
    assert (bag_dir / 'killed_0.mcap.damaged').exists()
    # A bag that only lacks metadata.yaml gets it, and the file stays as it was.
    complete = tmp_path / 'complete'
    write_session(complete, count=20)
    (complete / 'metadata.yaml').unlink()
    before = (complete / 'complete_0.mcap').read_bytes()
    again = recover(complete)
    assert not again.rewritten and again.kept == 41
    assert (complete / 'complete_0.mcap').read_bytes() == before
    with pytest.raises(BagError, match='empty file'):
        empty = tmp_path / 'empty'
        empty.mkdir()
        (empty / 'empty_0.mcap').write_bytes(b'')
        recover(empty)


def test_a_bag_is_never_overwritten(tmp_path):
    write_session(tmp_path / 'one', count=1)
    with pytest.raises(BagWriteError, match='exists already'):
        BagWriter(tmp_path / 'one')


def test_definitions_carry_every_dependency_and_rosidls_hash():
    library = TypeLibrary()
    text = library.definition(MODEL)
    assert 'MSG: std_msgs/Header' in text and 'MSG: builtin_interfaces/Time' in text
    assert library.type_hash(VECTOR) == library.typestore.hash_rihs01(VECTOR)
    assert not library.has('no_such_pkg/msg/Thing')
    with pytest.raises(DefinitionError, match='no_such_pkg/msg/Thing'):
        library.definition('no_such_pkg/msg/Thing')
    with pytest.raises(DefinitionError, match='package/msg/Name'):
        library.definition('nonsense')


def test_qos_round_trip_and_the_recorders_matching_profile():
    for profile in (STREAM, LATCHED):
        back = to_rclpy(from_rclpy(profile))
        assert (back.reliability, back.durability, back.depth) == \
            (profile.reliability, profile.durability, profile.depth)
    mixed = serving_profile([STREAM, LATCHED], 1000)
    assert mixed.reliability == ReliabilityPolicy.BEST_EFFORT
    assert mixed.durability == DurabilityPolicy.VOLATILE
    latched = serving_profile([LATCHED, LATCHED], 5)
    assert latched.reliability == ReliabilityPolicy.RELIABLE
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL and latched.depth == 5


def test_a_played_stream_keeps_a_history_for_late_readers_and_a_latched_topic_a_short_one():
    stream = play_profile([from_rclpy(STREAM)])
    assert (stream.reliability, stream.depth) == (ReliabilityPolicy.BEST_EFFORT, PLAY_DEPTH)
    assert play_profile([]).depth == PLAY_DEPTH
    latched = play_profile([from_rclpy(LATCHED)])
    assert (latched.durability, latched.depth) == (DurabilityPolicy.TRANSIENT_LOCAL,
                                                   LATCHED_PLAY_DEPTH)
    deep = QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE)
    assert play_profile([from_rclpy(deep)]).depth == 500


def test_topic_selection():
    default = TopicSelection('skin')
    assert default.wants(SEG.curvature) and default.wants(CLOCK)
    assert not default.wants(SegmentNames('other', 'seg0').curvature)
    assert not default.wants(f'{SEG.learn_stiffness}/_action/status')
    import re

    chosen = TopicSelection('skin', frozenset({'/a'}), exclude=re.compile('curvature'))
    assert chosen.wants('/a') and not chosen.wants(SEG.curvature)
    assert chosen.missing(['/b']) == ['/a']
    assert TopicSelection('skin', everything=True).wants('/anything')


def test_info_and_play_plan_take_a_rosbags_mcap_bag_and_skip_unknown_types(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer

    from skin_bag.player import plan
    from skin_ros.declarations.player_parameters import PlayerParameters

    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg('float64 value\n', 'foreign_msgs/msg/Reading'))
    path = tmp_path / 'foreign'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        chatter = writer.add_connection('/chatter', 'std_msgs/msg/String', typestore=store)
        reading = writer.add_connection('/reading', 'foreign_msgs/msg/Reading', typestore=store)
        for i in range(3):
            writer.write(chatter, 10 + i, store.serialize_cdr(
                store.types['std_msgs/msg/String'](data=str(i)), 'std_msgs/msg/String'))
            writer.write(reading, 11 + i, store.serialize_cdr(
                store.types['foreign_msgs/msg/Reading'](value=float(i)),
                'foreign_msgs/msg/Reading'))
    bag = open_bag(path)
    assert bag.storage == 'mcap' and bag.count == 6
    assert 'Topic: /reading | Type: foreign_msgs/msg/Reading | Count: 3' in describe(bag)
    # Its own definitions decode both types, the foreign one included.
    decoded = [bag.typestore().deserialize_cdr(m.data, bag.topics[m.topic].msgtype)
               for m in bag.messages()]
    assert [getattr(d, 'value', None) for d in decoded[1::2]] == [0.0, 1.0, 2.0]
    chosen = plan(bag, PlayerParameters(bag=str(path)))
    assert chosen.topics == {'/chatter': '/chatter'}
    assert 'foreign_msgs/msg/Reading' in chosen.skipped['/reading']
