"""CDR decoders compiled once per message type from the ros2msg schema a bag carries for it."""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Callable, Sequence
from dataclasses import dataclass
import keyword
import re
import struct
from typing import Any

from skin_ros.definitions import SEPARATOR

#: The separator line as a reader meets it (trailing spaces or a CR left by another writer).
_SEPARATOR_LINE = re.compile('^' + SEPARATOR.strip() + r'\s*$', re.MULTILINE)
#: Little-endian plain CDR (XCDR1), the encapsulation rosbag2 and rmw_fastrtps write.
CDR_LE = b'\x00\x01'
#: ros2msg primitive types: their struct code and size (= CDR alignment).
PRIMITIVES: dict[str, tuple[str, int]] = {
    'bool': ('?', 1), 'byte': ('B', 1), 'char': ('B', 1), 'int8': ('b', 1), 'uint8': ('B', 1),
    'int16': ('h', 2), 'uint16': ('H', 2), 'int32': ('i', 4), 'uint32': ('I', 4),
    'int64': ('q', 8), 'uint64': ('Q', 8), 'float32': ('f', 4), 'float64': ('d', 8),
}
#: Octet sequences decode to bytes, as the wire holds them (ROS 2's byte is an unsigned octet;
#: rosbags reads it as int8).
OCTETS = {'byte', 'char', 'uint8'}
_FIELD = re.compile(
    r'^(?P<type>[A-Za-z][\w/]*(?:<=\d+)?)(?P<array>\[(?P<bound><=)?(?P<size>\d*)\])?\s+'
    r'(?P<name>[A-Za-z]\w*)(?:\s+.*)?$')  # a default value may follow the name
_CONSTANT = re.compile(r'^\S+\s+[A-Za-z]\w*\s*=')


class CdrError(ValueError):
    """A schema this compiler does not take, or a message that does not decode."""


@dataclass(frozen=True)
class Field:
    """One field of a ros2msg definition: its element type, name and array shape."""

    type: str  # primitive name, 'string', or a message type 'pkg/Name'
    name: str
    array: int | None = None  # None: a single value; 0: a sequence; N: a fixed array of N


def parse_schema(msgtype: str, text: str) -> dict[str, list[Field]]:
    """
    Parse a ros2msg schema (the type's text, then 'MSG: pkg/Name' dependencies) into fields.

    Keys are 'pkg/Name'. Constants and comments are not fields; a field type with no package is
    the package of the definition it is in (ros2msg's rule), Header is std_msgs/Header.
    """
    definitions: dict[str, list[Field]] = {}
    for index, block in enumerate(_SEPARATOR_LINE.split(text)):
        lines = block.strip('\n').splitlines()
        name = short_type(msgtype)
        if index > 0:
            header = next((line for line in lines if line.strip()), '')
            if not header.startswith('MSG: '):
                raise CdrError(f'{msgtype}: dependency block {index} has no "MSG: " line')
            name = short_type(header[5:].strip())
            lines = lines[lines.index(header) + 1:]
        package = name.split('/')[0]
        fields = []
        for raw in lines:
            line = raw.split('#', 1)[0].strip()
            if not line:
                continue
            if _CONSTANT.match(line):
                continue
            match = _FIELD.match(line)
            if match is None:
                raise CdrError(f'{msgtype}: cannot read the line {raw.strip()!r} of {name}')
            kind = match['type']
            kind = re.sub(r'<=\d+$', '', kind)  # a bounded string decodes as a string
            if kind not in PRIMITIVES and kind not in ('string', 'wstring'):
                kind = 'std_msgs/Header' if kind == 'Header' else short_type(
                    kind if '/' in kind else f'{package}/{kind}')
            array = None if match['array'] is None else (
                0 if match['bound'] or not match['size'] else int(match['size']))
            fields.append(Field(kind, match['name'], array))
        definitions.setdefault(name, fields)
    return definitions


def short_type(msgtype: str) -> str:
    """Return 'pkg/Name' of 'pkg/msg/Name' or 'pkg/Name'."""
    parts = msgtype.split('/')
    return f'{parts[0]}/{parts[-1]}' if len(parts) >= 2 else msgtype


def _pad(size: int) -> str:
    """
    Return the padding before a ``size``-byte primitive at offset p of the data, as source.

    CDR aligns to the primitive's size counted from the end of the 4-byte encapsulation header,
    (4 - p) mod size; for sizes up to 4 that is -p mod size.
    """
    return f'(4 - p) & {size - 1}' if size == 8 else f'-p & {size - 1}'


def _count(item: Field) -> tuple[list[str], str]:
    """Return the lines reading an array's length (a sequence's, from the data) and its name."""
    if item.array == 0:
        return ['p += -p & 3', 'n, = _u32(b, p)', 'p += 4'], 'n'
    return [], str(item.array)


def _first_element(count: str, size: int) -> list[str]:
    """Return the padding before an array's first element: Fast CDR pads only when it has one."""
    return [f'if {count}:', f'    p += {_pad(size)}'] if size > 1 else []


class _Compiler:
    """
    Python source decoding message types: one function per type a sequence holds, the rest inline.

    A run of single primitives that starts with its widest decodes in one ``struct`` call: from an
    offset aligned to the widest, the padding inside the run is fixed.
    """

    def __init__(self, definitions: dict[str, list[Field]]) -> None:
        self.definitions = definitions
        self.names: dict[str, str] = {}
        self.classes: dict[str, Any] = {}
        self.sources: list[str] = []
        self.counter = 0

    def variable(self) -> str:
        self.counter += 1
        return f'v{self.counter}'

    def members(self, msgtype: str) -> list[Field]:
        fields = self.definitions.get(msgtype)
        if fields is None:
            raise CdrError(f'the schema does not define {msgtype}')
        # A message without fields is serialized as one octet (rosidl's placeholder member).
        return fields or [Field('uint8', 'structure_needs_at_least_one_member')]

    def cls(self, msgtype: str) -> str:
        name = f'_class_{msgtype.replace("/", "_")}'
        if name not in self.classes:
            self.classes[name] = namedtuple(
                msgtype.split('/')[-1],
                [f'{f.name}_' if keyword.iskeyword(f.name) else f.name
                 for f in self.members(msgtype)])
        return name

    def function(self, msgtype: str) -> str:
        """Return the name of a function ``(b, p) -> (message, p)`` for ``msgtype``."""
        if msgtype in self.names:
            return self.names[msgtype]
        name = f'_decode_{len(self.names)}'
        self.names[msgtype] = name
        lines = self.message(msgtype, 'm')
        self.sources.append('\n'.join([f'def {name}(b, p):', *('    ' + line for line in lines),
                                        '    return m, p']))
        return name

    def message(self, msgtype: str, target: str) -> list[str]:
        """Lines decoding ``msgtype`` at p into ``target``, leaving p after it."""
        fields = self.members(msgtype)
        lines: list[str] = []
        values: list[str] = []
        index = 0
        while index < len(fields):
            run = self.primitive_run(fields, index)
            if len(run) > 1:
                lines += self.unpack_run(run, values)
                index += len(run)
                continue
            value = self.variable()
            lines += self.field(fields[index], value)
            values.append(value)
            index += 1
        lines.append(f'{target} = {self.cls(msgtype)}({", ".join(values)})')
        return lines

    @staticmethod
    def primitive_run(fields: list[Field], index: int) -> list[Field]:
        run: list[Field] = []
        widest = 0
        for item in fields[index:]:
            if item.array is not None or item.type not in PRIMITIVES:
                break
            size = PRIMITIVES[item.type][1]
            if not run:
                widest = size
            elif size > widest:
                break
            run.append(item)
        return run

    def unpack_run(self, run: list[Field], values: list[str]) -> list[str]:
        widest = PRIMITIVES[run[0].type][1]
        layout = ''
        offset = 0
        names = []
        for item in run:
            code, size = PRIMITIVES[item.type]
            pad = -offset % size
            layout += f'{pad}x' if pad else ''
            layout += code
            offset += pad + size
            names.append(self.variable())
        values += names
        align = [f'p += {_pad(widest)}'] if widest > 1 else []
        return align + [f"{', '.join(names)}, = _unpack('<{layout}', b, p)", f'p += {offset}']

    def field(self, item: Field, target: str) -> list[str]:
        kind = item.type
        if item.array is None:
            return self.single(kind, target)
        lines, count = _count(item)
        if kind in PRIMITIVES:
            code, size = PRIMITIVES[kind]
            align = _first_element(count, size)
            if kind in OCTETS:
                return lines + align + [f'{target} = b[p:p + {count}]', f'p += {count}']
            return lines + align + [f"{target} = _unpack(f'<{{{count}}}{code}', b, p)",
                                    f'p += {size} * {count}']
        if kind == 'string':
            inner = self.single(kind, 'x')
            return lines + [f'{target} = []', f'for _ in range({count}):',
                            *('    ' + line for line in inner), f'    {target}.append(x)']
        function = self.function(kind)
        return lines + [f'{target} = []', f'for _ in range({count}):',
                        f'    x, p = {function}(b, p)', f'    {target}.append(x)']

    def single(self, kind: str, target: str) -> list[str]:
        if kind in PRIMITIVES:
            code, size = PRIMITIVES[kind]
            align = [f'p += {_pad(size)}'] if size > 1 else []
            return align + [f"{target}, = _unpack('<{code}', b, p)", f'p += {size}']
        if kind == 'string':
            # The length counts the terminating NUL, which is not the string's.
            return ['p += -p & 3', 'n, = _u32(b, p)',
                    f'{target} = b[p + 4:p + 3 + n].decode()', 'p += 4 + n']
        return self.message(kind, target)

    # --- projections: the wanted fields decoded, the others walked past -------------------
    def project(self, msgtype: str, wanted: dict[str, Any], targets: dict[str, str],
                prefix: str = '') -> list[str]:
        """
        Lines decoding the ``wanted`` tree of ``msgtype`` at p, each leaf into a variable.

        ``wanted`` maps a field name to True (decode it whole) or to the tree of its own wanted
        fields; ``targets`` receives each leaf's dotted path and its variable.
        """
        lines: list[str] = []
        for item in self.members(msgtype):
            want = wanted.get(item.name)
            if want is None:
                lines += self.skip(item)
            elif want is True:
                target = self.variable()
                lines += self.field(item, target)
                targets[prefix + item.name] = target
            else:
                lines += self.project(item.type, want, targets, f'{prefix}{item.name}.')
        return lines

    def skip(self, item: Field) -> list[str]:
        """Lines moving p past ``item`` without building its value."""
        kind = item.type
        if item.array is None:
            return self.skip_single(kind)
        lines, count = _count(item)
        if kind in PRIMITIVES:
            size = PRIMITIVES[kind][1]
            return lines + _first_element(count, size) + [f'p += {size} * {count}']
        return lines + [f'for _ in range({count}):',
                        *('    ' + line for line in self.skip_single(kind))]

    def skip_single(self, kind: str) -> list[str]:
        if kind in PRIMITIVES:
            size = PRIMITIVES[kind][1]
            return ([f'p += {_pad(size)}'] if size > 1 else []) + [f'p += {size}']
        if kind == 'string':
            return ['p += -p & 3', 'n, = _u32(b, p)', 'p += 4 + n']
        lines: list[str] = []
        for item in self.members(kind):
            lines += self.skip(item)
        return lines


def _tree(msgtype: str, paths: Sequence[str], definitions: dict[str, list[Field]]
          ) -> dict[str, Any]:
    """Return the dotted ``paths`` as a tree of field names; CdrError for one the type lacks."""
    tree: dict[str, Any] = {}
    for path in paths:
        node = tree
        kind = short_type(msgtype)
        parts = path.split('.')
        for depth, name in enumerate(parts):
            fields = {f.name: f for f in definitions.get(kind, [])}
            if name not in fields:
                raise CdrError(f'{msgtype}: no field {".".join(parts[:depth + 1])!r}')
            item = fields[name]
            if depth == len(parts) - 1:
                if name in node:
                    raise CdrError(f'{msgtype}: {path!r} overlaps another path')
                node[name] = True
                break
            if item.array is not None or item.type in PRIMITIVES or item.type == 'string':
                raise CdrError(f'{msgtype}: {".".join(parts[:depth + 1])!r} has no fields to '
                               'select (an array or a primitive: take it whole)')
            child = node.setdefault(name, {})
            if child is True:
                raise CdrError(f'{msgtype}: {path!r} overlaps another path')
            node = child
            kind = item.type
    return tree


def compile_decoder(msgtype: str, schema: str,
                    paths: Sequence[str] | None = None) -> Callable[[bytes], Any]:
    """
    Return a function decoding one serialized ``msgtype`` (encapsulation header and CDR body).

    Messages come back as named tuples with the fields' names; float and integer arrays as tuples,
    octet arrays as bytes, strings as str. With ``paths`` (dotted field names, 'header.stamp',
    'vector.x'), a tuple of those fields' values in that order, the rest of the message walked
    past without being built: the least work for a reader that needs a few fields. Raises
    CdrError for a schema it does not take (wide strings, a type the schema does not define) or
    a path the type does not have.
    """
    definitions = parse_schema(msgtype, schema)
    for fields in definitions.values():
        for item in fields:
            if item.type == 'wstring':
                raise CdrError(f'{msgtype}: wide strings are not decoded here')
    compiler = _Compiler(definitions)
    if paths is None:
        top = compiler.function(short_type(msgtype))
    else:
        targets: dict[str, str] = {}
        lines = compiler.project(short_type(msgtype), _tree(msgtype, paths, definitions),
                                 targets)
        values = ', '.join(targets[path] for path in paths)
        top = '_project'
        compiler.sources.append('\n'.join(
            ['def _project(b, p):', *('    ' + line for line in lines),
             f'    return ({values},), p']))
    scope: dict[str, Any] = {'_unpack': struct.unpack_from,
                             '_u32': struct.Struct('<I').unpack_from, **compiler.classes}
    exec('\n\n'.join(compiler.sources), scope)
    function = scope[top]

    def decode(data: bytes) -> Any:
        data = bytes(data)  # a memoryview or bytearray too (bytes(b) of bytes b is b itself)
        if data[:2] != CDR_LE:
            raise CdrError(f'{msgtype}: encapsulation {data[:2].hex()} is not little-endian CDR')
        try:
            value, end = function(data, 4)
        except (struct.error, UnicodeDecodeError, IndexError) as error:
            raise CdrError(f'{msgtype}: {error}') from None
        if end > len(data):
            raise CdrError(f'{msgtype}: {len(data)} bytes, cut off (its fields take {end})')
        return value

    return decode

