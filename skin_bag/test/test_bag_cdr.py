"""Tier 1: skin_bag.cdr's compiled decoders against rosbags' on the same bytes."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

from skin_bag.cdr import CdrError, compile_decoder, parse_schema
from skin_bag.reader import open_bag
from skin_ros.definitions import SEPARATOR, TypeLibrary
from skin_testing.workspace import REPO


def same(ours, theirs, where='msg'):
    """Assert a compiled decoder's value equals rosbags' (arrays as numpy, messages as classes)."""
    if hasattr(ours, '_fields'):
        for name in ours._fields:
            same(getattr(ours, name), getattr(theirs, name), f'{where}.{name}')
    elif isinstance(ours, list):
        assert len(ours) == len(theirs), where
        for index, (a, b) in enumerate(zip(ours, theirs, strict=True)):
            same(a, b, f'{where}[{index}]')
    elif isinstance(ours, bytes):
        # An octet array: rosbags reads ROS 2's byte as int8, its bits are the same.
        assert list(ours) == np.asarray(theirs).astype(np.int8).view(np.uint8).tolist(), where
    elif isinstance(ours, tuple):
        values = theirs.tolist() if hasattr(theirs, 'tolist') else list(theirs)
        assert list(ours) == values, where
    else:
        value = theirs.item() if hasattr(theirs, 'item') else theirs
        assert ours == value and type(ours) is type(value), (where, ours, value)


@pytest.mark.parametrize('name', ['dragon', 'smooth', 'stack'])
def test_every_message_of_the_reference_bags_decodes_as_rosbags_decodes_it(name):
    bag = open_bag(REPO / 'bags' / name)
    store = bag.typestore()
    decoders = {t: compile_decoder(i.msgtype, i.definition) for t, i in bag.topics.items()}
    count = 0
    for message in bag.messages(ordered=False):
        msgtype = bag.topics[message.topic].msgtype
        same(decoders[message.topic](message.data),
             store.deserialize_cdr(message.data, msgtype), message.topic)
        count += 1
    assert count == bag.count


#: Every shape the compiler takes: the alignments after a string and after an empty array (Fast
#: CDR pads before an array's first element only), bounded and fixed arrays, nested sequences,
#: constants and defaults that are not fields.
SHAPES = f"""\
uint8 FLAG=3
string LABEL="x"  # a constant string
uint8 a
float64 b
string s
float64[] empty
uint16 after_empty
float32[3] fixed
int8[<=4] bounded
string<=8 short
byte[] blob
bool[] flags
int64 big 7
test_msgs/Inner[] inners
test_msgs/Inner[2] pair
test_msgs/Inner one
string[] words
uint64 last
{SEPARATOR}MSG: test_msgs/Inner
builtin_interfaces/Time stamp
string name
float64[] values
{SEPARATOR}MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


@pytest.fixture(scope='module')
def shapes():
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(SHAPES, 'test_msgs/msg/Shapes'))
    return store


def _inner(store, name, values):
    time = store.types['builtin_interfaces/msg/Time'](sec=-3, nanosec=7)
    return store.types['test_msgs/msg/Inner'](stamp=time, name=name,
                                              values=np.array(values, dtype=np.float64))


@pytest.mark.parametrize('texts', [('', 'a'), ('abc', 'xyzzy12'), ('seven77', '')])
def test_every_shape_decodes_as_rosbags_decodes_it(shapes, texts):
    store = shapes
    msg = store.types['test_msgs/msg/Shapes'](
        a=1, b=2.5, s=texts[0], empty=np.array([], dtype=np.float64), after_empty=65535,
        fixed=np.array([1.5, -2.0, 3.25], dtype=np.float32),
        bounded=np.array([-1, 2, -3], dtype=np.int8), short=texts[1],
        blob=np.frombuffer(b'\x00\xff\x10', dtype=np.uint8), flags=np.array([True, False]),
        big=-(2**62), inners=[_inner(store, 'one', [1.0]), _inner(store, '', [])],
        pair=[_inner(store, 'p', [2.0, 3.0]), _inner(store, 'q', [])],
        one=_inner(store, texts[1], [4.0]), words=['', 'ab', texts[0]], last=2**64 - 1)
    data = store.serialize_cdr(msg, 'test_msgs/msg/Shapes')
    decoded = compile_decoder('test_msgs/msg/Shapes', SHAPES)(data)
    same(decoded, store.deserialize_cdr(data, 'test_msgs/msg/Shapes'))
    assert decoded.blob == b'\x00\xff\x10' and decoded.words == ['', 'ab', texts[0]]


def test_constants_and_defaults_are_not_fields():
    fields = parse_schema('test_msgs/msg/Shapes', SHAPES)['test_msgs/Shapes']
    names = [f.name for f in fields]
    assert 'FLAG' not in names and 'LABEL' not in names
    assert names[:3] == ['a', 'b', 's'] and 'big' in names
    assert {f.name: f.array for f in fields}['fixed'] == 3
    assert {f.name: f.array for f in fields}['bounded'] == 0


def test_an_installed_definition_compiles_as_its_bag_carries_it():
    library = TypeLibrary()
    for msgtype in ('rcl_interfaces/msg/ParameterEvent', 'diagnostic_msgs/msg/DiagnosticArray',
                    'skin_interfaces/msg/SegmentModel', 'std_msgs/msg/Float64MultiArray'):
        compile_decoder(msgtype, library.definition(msgtype))


def test_what_it_does_not_take_is_refused_with_the_type_named():
    decode = compile_decoder('std_msgs/msg/String', 'string data\n')
    assert decode(b'\x00\x01\x00\x00\x03\x00\x00\x00ab\x00').data == 'ab'
    with pytest.raises(CdrError, match='std_msgs/msg/String: encapsulation 0000 is not little'):
        decode(b'\x00\x00\x00\x00\x00\x00\x00\x03ab\x00')
    with pytest.raises(CdrError, match='std_msgs/msg/String: '):
        decode(b'\x00\x01\x00\x00\x09\x00')  # cut inside the length
    with pytest.raises(CdrError, match='std_msgs/msg/String: 11 bytes, cut off'):
        decode(b'\x00\x01\x00\x00\x09\x00\x00\x00ab\x00')  # a string longer than the data
    with pytest.raises(CdrError, match='wide strings'):
        compile_decoder('test_msgs/msg/W', 'wstring w\n')
    with pytest.raises(CdrError, match='does not define test_msgs/Missing'):
        compile_decoder('test_msgs/msg/Outer', 'test_msgs/Missing m\n')
    with pytest.raises(CdrError, match=r"cannot read the line '\?\? what'"):
        compile_decoder('test_msgs/msg/Bad', '?? what\n')


#: Projections of the reference bags' types the Session reads, and of every shape above.
PROJECTIONS = {
    'std_msgs/msg/Float64MultiArray': [('data',), ('layout.data_offset', 'data'),
                                       ('layout.dim',)],
    'geometry_msgs/msg/Vector3Stamped': [('header.stamp', 'vector'),
                                         ('vector.y', 'header.frame_id'),
                                         ('header.stamp.nanosec',)],
    'rosgraph_msgs/msg/Clock': [('clock',), ('clock.sec', 'clock.nanosec')],
}


def _at(msg, path):
    for name in path.split('.'):
        msg = getattr(msg, name)
    return msg


@pytest.mark.parametrize('name', ['dragon', 'stack'])
def test_a_projection_gives_the_fields_the_whole_message_has(name):
    bag = open_bag(REPO / 'bags' / name)
    topics = {t: i for t, i in bag.topics.items() if i.msgtype in PROJECTIONS}
    whole = {t: compile_decoder(i.msgtype, i.definition) for t, i in topics.items()}
    projected = {(t, paths): compile_decoder(i.msgtype, i.definition, paths)
                 for t, i in topics.items() for paths in PROJECTIONS[i.msgtype]}
    for message in bag.messages(list(topics), ordered=False):
        msg = whole[message.topic](message.data)
        for (topic, paths), decode in projected.items():
            if topic == message.topic:
                assert decode(message.data) == tuple(_at(msg, p) for p in paths), (topic, paths)


def test_a_projection_of_every_shape_walks_past_the_rest(shapes):
    store = shapes
    msg = store.types['test_msgs/msg/Shapes'](
        a=9, b=-1.0, s='walk', empty=np.array([], dtype=np.float64), after_empty=7,
        fixed=np.array([1.0, 2.0, 3.0], dtype=np.float32), bounded=np.array([1], dtype=np.int8),
        short='s', blob=np.frombuffer(b'\x01', dtype=np.uint8), flags=np.array([True]), big=5,
        inners=[_inner(store, 'i', [1.0, 2.0])] * 3, pair=[_inner(store, 'a', []),
                                                          _inner(store, 'bb', [9.0])],
        one=_inner(store, 'one', [4.0, 5.0]), words=['x', 'yz'], last=11)
    data = bytes(store.serialize_cdr(msg, 'test_msgs/msg/Shapes'))
    whole = compile_decoder('test_msgs/msg/Shapes', SHAPES)(data)
    for paths in (('last',), ('one.values', 'a'), ('one.stamp.sec', 'words'),
                  ('after_empty', 'one.name', 'last'), ('pair', 'big')):
        decoded = compile_decoder('test_msgs/msg/Shapes', SHAPES, paths)(data)
        assert decoded == tuple(_at(whole, p) for p in paths), paths


def test_a_projection_refuses_a_field_the_type_lacks():
    schema = TypeLibrary().definition('geometry_msgs/msg/Vector3Stamped')
    with pytest.raises(CdrError, match="no field 'vector.w'"):
        compile_decoder('geometry_msgs/msg/Vector3Stamped', schema, ('vector.w',))
    with pytest.raises(CdrError, match="'header.frame_id' has no fields to select"):
        compile_decoder('geometry_msgs/msg/Vector3Stamped', schema, ('header.frame_id.x',))
    with pytest.raises(CdrError, match="'vector.x' overlaps another path"):
        compile_decoder('geometry_msgs/msg/Vector3Stamped', schema, ('vector', 'vector.x'))
