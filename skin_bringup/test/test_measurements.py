import numpy as np
import pytest

from skin_bringup.measurements import COUNTS, FORCE, LENGTH, PRESSURE, read_table
from skin_model.config import ConfigError
from skin_model.units import INCH, LBF, PSI


def table(tmp_path, text, name='data.csv', encoding='utf-8'):
    path = tmp_path / name
    path.write_bytes(text.encode(encoding))
    return read_table(path)


def values(tmp_path, text, quantity):
    return table(tmp_path, text).column(quantity).values.tolist()


@pytest.mark.parametrize(('header', 'factor'), [
    ('length_m', 1.0), ('length_mm', 1e-3), ('Length (mm)', 1e-3), ('length [cm]', 1e-2),
    ('LENGTH MM', 1e-3), ('length/mm', 1e-3), ('sensor-length_in', INCH), ('l_mm', 1e-3),
])
def test_length_units_from_the_name(tmp_path, header, factor):
    assert values(tmp_path, f'{header},x\n95.5,1\n', LENGTH) == pytest.approx([95.5 * factor])


@pytest.mark.parametrize(('header', 'factor'), [
    ('pressure_Pa', 1.0), ('pressure_kPa', 1e3), ('Pressure (MPa)', 1e6), ('p_bar', 1e5),
    ('pressure_psi', PSI), ('pressure [psig]', PSI),
])
def test_pressure_units(tmp_path, header, factor):
    assert values(tmp_path, f'{header}\n15\n', PRESSURE) == pytest.approx([15 * factor])


@pytest.mark.parametrize(('header', 'factor'), [
    ('force_N', 1.0), ('Load (kN)', 1e3), ('force [mN]', 1e-3), ('F_lbf', LBF),
])
def test_force_units(tmp_path, header, factor):
    assert values(tmp_path, f'{header}\n-2.5\n', FORCE) == pytest.approx([-2.5 * factor])


@pytest.mark.parametrize('header', ['IC', 'counts', 'Reading', 'counts_IC', 'reading (IC)'])
def test_counts_are_in_ic_named_or_not(tmp_path, header):
    column = table(tmp_path, f'{header}\n22000\n').column(COUNTS)
    assert column.values.tolist() == [22000.0] and column.unit == 'IC'


def test_semicolons_with_decimal_commas(tmp_path):
    data = table(tmp_path, 'time [s];pressure [kPa];length [mm];force [N]\n'
                           '0,5;68,948;120,000;18,52\n1;103;110;-0,5e-1\n')
    assert data.delimiter == ';' and data.decimal_comma
    assert data.column(PRESSURE).values.tolist() == pytest.approx([68948.0, 103e3])
    assert data.column(LENGTH).values.tolist() == pytest.approx([0.120, 0.110])
    assert data.column(FORCE).values.tolist() == pytest.approx([18.52, -0.05])


def test_tabs(tmp_path):
    assert values(tmp_path, 'length_mm\tIC\n95,5\t22000\n', LENGTH) == pytest.approx([0.0955])


def test_comma_files_keep_the_decimal_point(tmp_path):
    # With commas between fields a decimal comma would be a field of its own: refused as such.
    with pytest.raises(ConfigError, match=r'line 2: 3 values but the header \(line 1\) names 2'):
        table(tmp_path, 'length_mm,IC\n95,5,22000\n')


def test_a_units_row_below_the_header(tmp_path):
    data = table(tmp_path, '"Time","Extension","Length","Load"\n"(s)","(mm)","(mm)","(N)"\n'
                           '0.0,0.0,95.0,1.5\n0.5,1.0,96.0,1.7\n')
    assert data.units_line == 2
    assert data.column(LENGTH).values.tolist() == pytest.approx([0.095, 0.096])
    assert data.column(FORCE).values.tolist() == pytest.approx([1.5, 1.7])


def test_a_first_row_of_numbers_gone_wrong_is_data_not_units(tmp_path):
    # An unclosed quote swallows the row into one cell: a bad number, not a units row.
    with pytest.raises(ConfigError, match=r"line 2, column 1 \('length_mm'\): expected a number "
                                          r"in mm, got '95,1'"):
        table(tmp_path, 'length_mm,IC\n"95,1\n100,2\n').column(LENGTH)


def test_a_units_row_that_disagrees_with_the_name(tmp_path):
    with pytest.raises(ConfigError, match=r"line 1, column 1 \('length_mm'\): the name gives the "
                                          r"unit 'mm' but the units row \(line 2\) gives 'm'"):
        table(tmp_path, 'length_mm,IC\nm,IC\n0.1,22000\n').column(LENGTH)


def test_an_unknown_unit_in_the_units_row_names_that_line(tmp_path):
    with pytest.raises(ConfigError, match=r"line 2, column 1 \('Length'\): unknown length unit "
                                          r"'furlong'"):
        table(tmp_path, 'Length,IC\n(furlong),\n0.1,22000\n').column(LENGTH)


def test_comments_blank_lines_bom_and_trailing_separators(tmp_path):
    text = '\ufeff# from the machine\n\n# another comment\nlength_mm,IC,\n\n95,22000,\n100,22640\n'
    data = table(tmp_path, text)
    assert data.header_line == 4
    column = data.column(LENGTH)
    assert column.values.tolist() == pytest.approx([0.095, 0.100])
    assert column.lines == (6, 7)


def test_two_separators_in_the_header_are_refused(tmp_path):
    with pytest.raises(ConfigError, match=r'data.csv: line 1: the header holds both comma and '
                                          r'semicolon: cannot tell the separator'):
        table(tmp_path, 'length_mm;IC,force_N\n1;2\n')


@pytest.mark.parametrize('cell', ['nan', 'inf', '1e999', '1_000', '0x10', '1.2.3', '1,2,3',
                                  '1.234,5', '12 mm'])
def test_what_is_no_number(tmp_path, cell):
    with pytest.raises(ConfigError, match=r"line 2, column 1 \('length_mm'\): expected a number "
                                          r"in mm, got"):
        table(tmp_path, f'length_mm;IC\n{cell};22000\n').column(LENGTH)


def test_a_header_only_file_and_an_empty_file(tmp_path):
    with pytest.raises(ConfigError, match=r'line 1: a header but no rows of data below it'):
        table(tmp_path, 'length_mm,IC\n')
    with pytest.raises(ConfigError, match=r'no header: the file is empty or only comments'):
        table(tmp_path, '# nothing\n\n')


def test_an_empty_column_name(tmp_path):
    with pytest.raises(ConfigError, match=r'line 1, column 2: empty column name'):
        table(tmp_path, 'length_mm,,IC\n1,2,3\n')


def test_a_file_that_is_not_utf8(tmp_path):
    with pytest.raises(ConfigError, match=r'not UTF-8 text \(byte 8\)'):
        table(tmp_path, 'length_\xb5m,IC\n1,2\n', encoding='latin-1')


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match=r'gone.csv: cannot read file \(No such file'):
        read_table(tmp_path / 'gone.csv')


def test_columns_the_fits_do_not_read_are_passed_over(tmp_path):
    data = table(tmp_path, 'cycle,length_mm,IC,comment\n1,95,22000,first\n')
    used = [data.column(LENGTH), data.column(COUNTS)]
    assert data.passed_over(used) == ['cycle', 'comment']
    # A text column nobody reads is no error.
    assert np.array_equal(used[1].values, [22000.0])
