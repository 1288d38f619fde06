"""
Reading a materials testing machine's CSV: columns found by name, units from the header, SI out.

What is accepted (skin_bringup/README.md, "Calibrating a real skin"):

- UTF-8 text (a byte-order mark is fine). Blank lines and lines starting with ``#`` are skipped.
- The first other line is the header. Fields are separated by commas, semicolons or tabs, told
  from the header; a header holding two of them is refused. With semicolons or tabs a decimal
  comma (``1,5``) is read as 1.5.
- A column is found by its name (``Quantity.names``, any case, spaces or dashes for
  underscores), and its unit is written in the name (``length_mm``, ``length [mm]``,
  ``Length (mm)``, ``length mm``) or in a units row right below the header, as testing machine
  software writes it (``(mm)``, ``(N)``). No unit (where the quantity has no implied one), an
  unknown unit, a name and a units row that disagree, or two columns of one quantity are refused.
  Columns of no wanted quantity (time, cycle) are passed over.
- Values are plain decimal numbers (``-1.5``, ``2e-3``); anything else in a used column, an
  empty cell, NaN or infinity is refused, naming the line and the column.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
import csv
from dataclasses import dataclass, field, replace
import math
from pathlib import Path
import re

import numpy as np

from skin_model.config import ConfigError, read_text
from skin_model.units import INCH, LBF, MM, PSI
from skin_model.validation import FloatArray

_DELIMITERS = {',': 'comma', ';': 'semicolon', '\t': 'tab'}
_NUMBER = re.compile(r'[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?')
_LEADING_NUMBER = re.compile(r'\s*[+-]?\.?\d')
# "length [mm]", "Length (mm)": the unit in brackets at the end of the name.
_BRACKETED = re.compile(r'^(.*?)\s*[\[(]\s*([^\])]*?)\s*[\])]$')
#: Names of columns that hold a displacement from the start, not a length (testing machines
#: write "Extension"): refused with a hint, since the start length is not in the file.
DISPLACEMENT_NAMES = ('extension', 'displacement', 'position', 'crosshead')


def _units(*pairs: tuple[str, float]) -> dict[str, tuple[str, float]]:
    return {printed.lower(): (printed, factor) for printed, factor in pairs}


@dataclass(frozen=True)
class Quantity:
    """A quantity a column can hold: the names it goes by and its units, as factors to SI."""

    name: str  # in messages
    names: tuple[str, ...]  # accepted column names, lower case with underscores
    units: Mapping[str, tuple[str, float]]  # lower-case unit -> (as printed, factor to SI)
    si: str  # the SI unit values are returned in
    #: The unit of a column that gives none (counts are IC), or None: a unit is required.
    implied_unit: str | None = None
    #: Units that name the quantity but not as the fit needs it, and why (absolute pressure).
    refused_units: Mapping[str, str] = field(default_factory=dict)
    positive: bool = False  # values must be > 0

    def named(self, *names: str) -> Quantity:
        """Return the same quantity under other column names (a sensor's own counts column)."""
        return replace(self, names=tuple(_normalise(n) for n in names))

    def describe(self) -> str:
        """Say what a column of this quantity looks like, for the message that finds none."""
        names = ', '.join(self.names)
        if self.implied_unit is not None:
            return f'a {self.name} column named {names} (in {self.implied_unit})'
        units = ', '.join(printed for printed, _ in self.units.values())
        return (f'a {self.name} column named {names} with its unit, e.g. {self.names[0]}_'
                f'{list(self.units.values())[1][0]} (units: {units})')


LENGTH = Quantity(
    'length', ('length', 'sensor_length', 'actuator_length', 'l'),
    _units(('m', 1.0), ('mm', MM), ('cm', 1e-2), ('in', INCH)), 'm', positive=True,
)
COUNTS = Quantity(
    'counts', ('ic', 'counts', 'count', 'reading'), _units(('IC', 1.0), ('counts', 1.0)), 'IC',
    implied_unit='IC',
)
_ABSOLUTE = 'absolute pressure: the force surface takes gauge pressure (psi, psig, kPa, Pa, bar)'
PRESSURE = Quantity(
    'pressure', ('pressure', 'p'),
    _units(('Pa', 1.0), ('kPa', 1e3), ('MPa', 1e6), ('bar', 1e5), ('psi', PSI), ('psig', PSI)),
    'Pa', refused_units={'psia': _ABSOLUTE, 'bara': _ABSOLUTE},
)
FORCE = Quantity(
    'force', ('force', 'load', 'f'), _units(('N', 1.0), ('kN', 1e3), ('mN', 1e-3), ('lbf', LBF)),
    'N',
)


def _normalise(name: str) -> str:
    return re.sub(r'[\s\-]+', '_', name.strip().lower())


@dataclass(frozen=True)
class Header:
    """One column of the header: its text, its 1-based number and its units row cell, if any."""

    number: int
    text: str
    unit_cell: str | None

    def match(self, quantity: Quantity) -> tuple[bool, str | None]:
        """Whether this column holds ``quantity``, and the unit its name gives (None: none)."""
        bracketed = _BRACKETED.match(self.text)
        if bracketed:
            return _normalise(bracketed[1]) in quantity.names, bracketed[2] or None
        name = _normalise(self.text)
        if name in quantity.names:
            return True, None
        head, _, unit = name.rpartition('_')
        if not head:
            head, _, unit = name.rpartition('/')
        return bool(head) and head in quantity.names, unit or None


@dataclass(frozen=True)
class Column:
    """The values of one quantity, in SI, with the file line each came from."""

    quantity: Quantity
    header: str
    number: int  # 1-based column
    unit: str  # as the file gave it, printed form
    values: FloatArray  # SI
    lines: tuple[int, ...]

    @property
    def label(self) -> str:
        return f'column {self.number} ({self.header!r})'


@dataclass(frozen=True)
class Table:
    """A parsed file: its header and rows as text, turned into numbers column by column."""

    source: str
    header_line: int
    headers: tuple[Header, ...]
    rows: tuple[tuple[int, tuple[str, ...]], ...]  # (line, cells)
    delimiter: str
    decimal_comma: bool
    units_line: int | None = None  # the units row below the header, if there is one

    def _error(self, line: int | None, header: Header | None, problem: str) -> ConfigError:
        where = f'line {line}' if line is not None else ''
        if header is not None:
            where += f', column {header.number} ({header.text!r})' if where else (
                f'column {header.number} ({header.text!r})')
        return ConfigError(self.source, where, problem)

    def find(self, quantity: Quantity) -> tuple[Header, str | None] | None:
        """Return the column holding ``quantity`` and the unit its name gives, or None."""
        matches = []
        for header in self.headers:
            found, unit = header.match(quantity)
            if found:
                matches.append((header, unit))
        if len(matches) > 1:
            names = ' and '.join(f'{h.number} ({h.text!r})' for h, _ in matches)
            raise self._error(self.header_line, None,
                              f'columns {names} both hold {quantity.name}: keep one')
        return matches[0] if matches else None

    def column(self, quantity: Quantity) -> Column:
        """
        Return the values of ``quantity`` in SI.

        A missing column, a unit it cannot tell or a cell that is no number is a ConfigError
        naming the line and the column.
        """
        found = self.find(quantity)
        if found is None:
            raise self._error(self.header_line, None, self._missing(quantity))
        header, name_unit = found
        unit, factor = self._unit(quantity, header, name_unit)
        values, lines = [], []
        for line, cells in self.rows:
            cell = cells[header.number - 1].strip() if header.number <= len(cells) else ''
            if not cell:
                raise self._error(line, header, f'no value; expected a number in {unit}')
            number = _parse_number(cell, self.decimal_comma)
            if number is None or not math.isfinite(number):
                raise self._error(line, header, f'expected a number in {unit}, got {cell!r}')
            if quantity.positive and number <= 0.0:
                raise self._error(line, header, f'expected a {quantity.name} > 0 {unit}, '
                                                f'got {cell}')
            values.append(number * factor)
            lines.append(line)
        return Column(quantity, header.text, header.number, unit,
                      np.asarray(values, dtype=np.float64), tuple(lines))

    def has(self, quantity: Quantity) -> bool:
        return self.find(quantity) is not None

    def passed_over(self, used: Iterable[Column]) -> list[str]:
        """Headers of the columns no fit read (time, cycle, another sensor's counts)."""
        numbers = {c.number for c in used}
        return [h.text for h in self.headers if h.number not in numbers]

    def _missing(self, quantity: Quantity) -> str:
        found = ', '.join(repr(h.text) for h in self.headers)
        problem = f'no {quantity.name} column; expected {quantity.describe()}; found {found}'
        if quantity.name == LENGTH.name:
            for header in self.headers:
                if _normalise(_BRACKETED.sub(r'\1', header.text)).split('_')[0] in (
                        DISPLACEMENT_NAMES):
                    problem += (f'. Column {header.number} ({header.text!r}) is a displacement '
                                'from the start, not a length: add the start length to it and '
                                'name the column length_mm (or length_m)')
                    break
        return problem

    def _unit(self, quantity: Quantity, header: Header, name_unit: str | None
              ) -> tuple[str, float]:
        row_unit = header.unit_cell
        if name_unit and row_unit and name_unit.lower() != row_unit.lower():
            raise self._error(self.header_line, header,
                              f'the name gives the unit {name_unit!r} but the units row (line '
                              f'{self.units_line}) gives {row_unit!r}')
        unit = name_unit or row_unit or quantity.implied_unit
        # An error about a unit from the units row names that row's line.
        line = self.units_line if row_unit and not name_unit else self.header_line
        known = ', '.join(printed for printed, _ in quantity.units.values())
        if unit is None:
            name = quantity.names[0]
            raise self._error(line, header,
                              f'no unit: write it in the name ({name}_<unit> or {name} [<unit>]) '
                              f'or in a units row below the header (known {quantity.name} units: '
                              f'{known})')
        key = unit.lower()
        if key in quantity.refused_units:
            raise self._error(line, header, f'unit {unit!r} is {quantity.refused_units[key]}')
        if key not in quantity.units:
            raise self._error(line, header,
                              f'unknown {quantity.name} unit {unit!r} (known: {known})')
        return quantity.units[key]


def _trim(cells: list[str]) -> tuple[str, ...]:
    while cells and not cells[-1].strip():
        cells = cells[:-1]
    return tuple(cells)


def read_table(path: str | Path) -> Table:
    """Parse ``path`` as described in the module docstring; errors name file, line and column."""
    source = str(path)
    text = read_text(path)
    lines = [(number, line) for number, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.lstrip().startswith('#')]
    if not lines:
        raise ConfigError(source, '', 'no header: the file is empty or only comments')
    header_line, header_text = lines[0]
    present = [d for d in _DELIMITERS if d in header_text]
    if len(present) > 1:
        names = ' and '.join(_DELIMITERS[d] for d in present)
        raise ConfigError(source, f'line {header_line}',
                          f'the header holds both {names}: cannot tell the separator')
    delimiter = present[0] if present else ','
    parsed = [(number, _trim(next(csv.reader([line], delimiter=delimiter))))
              for number, line in lines]
    header_cells = parsed[0][1]
    if any(not cell.strip() for cell in header_cells):
        empty = next(i for i, cell in enumerate(header_cells, start=1) if not cell.strip())
        raise ConfigError(source, f'line {header_line}, column {empty}', 'empty column name')
    decimal_comma = delimiter != ','
    rows = parsed[1:]
    unit_cells: tuple[str | None, ...] = (None,) * len(header_cells)
    unit_line = None
    if rows and not any(_LEADING_NUMBER.match(cell) for cell in rows[0][1]):
        # A units row, as testing machine software writes one: "(s), (mm), (N)". A row with a
        # cell starting like a number ("95,1" of an unclosed quote) is data, refused as such.
        unit_line, cells = rows[0]
        if len(cells) > len(header_cells):
            raise ConfigError(source, f'line {unit_line}', f'{len(cells)} units for '
                              f'{len(header_cells)} columns named on line {header_line}')
        unit_cells = tuple(_unit_cell(cells[i]) if i < len(cells) else None
                           for i in range(len(header_cells)))
        rows = rows[1:]
    for number, cells in rows:
        if len(cells) > len(header_cells):
            raise ConfigError(source, f'line {number}', f'{len(cells)} values but the header '
                              f'(line {header_line}) names {len(header_cells)} columns')
    if not rows:
        raise ConfigError(source, f'line {header_line}', 'a header but no rows of data below it')
    headers = tuple(Header(i + 1, cell.strip(), unit_cells[i])
                    for i, cell in enumerate(header_cells))
    return Table(source, header_line, headers, tuple(rows), delimiter, decimal_comma, unit_line)


def _parse_number(cell: str, decimal_comma: bool) -> float | None:
    """Return the plain decimal number in ``cell``, or None (``1_000``, ``nan`` are not)."""
    cell = cell.strip()
    if decimal_comma and cell.count(',') == 1 and '.' not in cell:
        cell = cell.replace(',', '.')
    return float(cell) if _NUMBER.fullmatch(cell) else None


def _unit_cell(cell: str) -> str | None:
    unit = cell.strip().strip('[]()').strip()
    return unit or None
