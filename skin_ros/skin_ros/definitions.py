"""Message definitions of the installed interface packages: ros2msg schemas, hashes, classes."""

# Shared by the recorder (a bag's schemas) and the viz node's Foxglove server (a live channel's).
# rosbags is imported where a type is parsed: a reader needing only SEPARATOR (the CDR decoders of
# skin_bag.cdr) loads none of it.

from __future__ import annotations

from collections.abc import Iterable
import importlib
import json
import os
from pathlib import Path
from typing import Any, TYPE_CHECKING

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

#: What separates two definitions in a ros2msg schema (rosbag2, MCAP's ros2msg encoding).
SEPARATOR = '=' * 80 + '\n'


class DefinitionError(LookupError):
    """A message type whose definition is not installed here; the message names it."""


def split_type(msgtype: str) -> tuple[str, str, str]:
    """Split 'pkg/msg/Name' into its parts; a malformed name raises DefinitionError."""
    parts = msgtype.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise DefinitionError(f'message type {msgtype!r} is not of the form package/msg/Name')
    return parts[0], parts[1], parts[2]


def _prefixes() -> list[Path]:
    paths = os.environ.get('AMENT_PREFIX_PATH', '')
    return [Path(p) for p in paths.split(os.pathsep) if p]


def _field_types(fields: Any) -> Iterable[str]:
    """Every message type a rosbags field list refers to (nested in arrays and sequences)."""
    for _, desc in fields:
        node: Any = desc
        while isinstance(node, tuple) and len(node) == 2 and isinstance(node[1], tuple):
            node = node[1][0] if isinstance(node[1][0], tuple) else node[1]
        kind, name = node
        if getattr(kind, 'name', '') == 'NAME':
            yield str(name)


class TypeLibrary:
    """
    The message types installed in the ament prefixes (AMENT_PREFIX_PATH), loaded as needed.

    ``definition`` gives the full ros2msg schema of a type, its own .msg text followed by that of
    every type it depends on, each after a separator line and ``MSG: pkg/Name`` as rosbag2 writes
    it, so a bag reads without this workspace. ``type_hash`` is the RIHS01 hash rosidl generated
    (``share/<pkg>/msg/<Name>.json``), or rosbags' when that file is missing. ``message_class``
    imports the rclpy class.
    """

    def __init__(self, prefixes: Iterable[Path] | None = None) -> None:
        from rosbags.typesys import get_typestore, Stores

        self.prefixes = list(prefixes) if prefixes is not None else _prefixes()
        self.typestore: Typestore = get_typestore(Stores.EMPTY)
        self._texts: dict[str, str] = {}
        self._dependencies: dict[str, tuple[str, ...]] = {}

    def _file(self, msgtype: str, suffix: str) -> Path | None:
        package, kind, name = split_type(msgtype)
        for prefix in self.prefixes:
            path = prefix / 'share' / package / kind / f'{name}{suffix}'
            if path.is_file():
                return path
        return None

    def _load(self, msgtype: str) -> None:
        from rosbags.typesys import get_types_from_msg

        pending = [msgtype]
        while pending:
            name = pending.pop()
            if name in self._texts:
                continue
            path = self._file(name, '.msg')
            if path is None:
                raise DefinitionError(
                    f'no definition of {name} installed (looked for share/'
                    f'{"/".join(split_type(name))}.msg under AMENT_PREFIX_PATH)')
            text = path.read_text()
            types = get_types_from_msg(text, name)
            self._texts[name] = text
            self._dependencies[name] = tuple(
                dict.fromkeys(t for fields in types.values() for t in _field_types(fields[1])))
            self.typestore.register(types)
            pending.extend(self._dependencies[name])

    def has(self, msgtype: str) -> bool:
        """Tell whether ``msgtype`` and everything it uses are installed here."""
        try:
            self._load(msgtype)
        except DefinitionError:
            return False
        return True

    def definition(self, msgtype: str) -> str:
        """Return the ros2msg schema text of ``msgtype`` with every dependency."""
        self._load(msgtype)
        order: list[str] = []
        pending = list(self._dependencies[msgtype])
        while pending:
            name = pending.pop(0)
            if name in order or name == msgtype:
                continue
            order.append(name)
            pending.extend(self._dependencies[name])
        parts = [self._texts[msgtype].rstrip('\n') + '\n']
        for name in order:
            package, _, short = split_type(name)
            parts.append(f'{SEPARATOR}MSG: {package}/{short}\n{self._texts[name].rstrip()}\n')
        return ''.join(parts)

    def type_hash(self, msgtype: str) -> str:
        """Return the RIHS01 type hash of ``msgtype``."""
        self._load(msgtype)
        path = self._file(msgtype, '.json')
        if path is not None:
            try:
                hashes = json.loads(path.read_text())['type_hashes']
                for entry in hashes:
                    if entry['type_name'] == msgtype:
                        return str(entry['hash_string'])
            except (KeyError, TypeError, ValueError):
                pass  # an unexpected file: rosbags computes the same hash
        return self.typestore.hash_rihs01(msgtype)


def message_class(msgtype: str) -> Any:
    """Import the rclpy class of ``msgtype``; DefinitionError when it is not installed."""
    package, kind, name = split_type(msgtype)
    try:
        module = importlib.import_module(f'{package}.{kind}')
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise DefinitionError(f'{msgtype} is not installed here (no Python module '
                              f'{package}.{kind} with {name})') from None


def typestore_from_definitions(definitions: dict[str, str]) -> Typestore:
    """
    Build a rosbags typestore from ros2msg schemas (a bag's own), without the installed ones.

    ``definitions`` maps a type name to its schema text, as a bag's channels carry them.
    """
    from rosbags.typesys import get_types_from_msg, get_typestore, Stores

    types: dict[str, Any] = {}
    for msgtype, text in definitions.items():
        types.update(get_types_from_msg(text, msgtype))
    store = get_typestore(Stores.EMPTY)
    store.register(types)
    return store
