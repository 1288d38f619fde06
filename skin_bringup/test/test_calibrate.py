import importlib.util
import os
import subprocess

import numpy as np
import pytest
import yaml

from skin_bringup import calibrate
from skin_bringup.calibrate import calibrate_actuator, calibrate_sensor, main
from skin_model import defaults
from skin_model.config import ConfigError, load_experiment, load_yaml, parse_skin
from skin_model.skin import ACTUATOR_NAMES, SENSOR_NAMES
from skin_model.units import MM, PSI
from skin_sim.presets import load_skin_preset
from skin_testing.graph import executable_path
from skin_testing.workspace import REPO

EXAMPLES = REPO / 'skin_bringup' / 'config' / 'calibration'
TRUTH = load_skin_preset('paper_2019').spec
NOMINAL = defaults.paper_skin()
# Stated tolerances of the recovery from the example files (3 IC sensor noise, 0.3 N load noise):
# an ordinary least-squares line through 330 samples reads lengths to a few micrometres, so
# 0.02 mm is several standard errors; the Eq 3 surface through 484 samples has a standard error of
# a few hundredths of a newton and the slack actuator (0 N, where the true surface is negative near
# 80 mm) biases it by up to about 0.3 N there, so 0.5 N over the whole grid.
LENGTH_TOLERANCE = 0.02 * MM  # m
SLOPE_TOLERANCE = 1e-3  # relative
FORCE_TOLERANCE = 0.5  # N
SENSOR_NOISE = 3.0  # IC, the true skin's (skin_sim presets/skins/paper_2019.yaml)
LOAD_NOISE = 0.3  # N, tools/make_calibration_examples.py
GRID = [(p * PSI, length) for p in np.linspace(10.0, 25.0, 16)
        for length in np.linspace(0.080, 0.120, 41)]


def sensor_file(name):
    return EXAMPLES / f'sensor_{name}.csv'


def actuator_file(name):
    return EXAMPLES / f'actuator_{name}.csv'


def length_error(calibration, truth):
    """Largest error (m) of ``calibration`` reading the true sensor over its calibrated range."""
    lengths = np.linspace(calibration.linear_min, calibration.linear_max, 51)
    return max(abs(calibration.length(truth.counts(x)) - x) for x in lengths)


def force_error(surface, truth):
    return max(abs(surface.force(p, x) - truth.force(p, x)) for p, x in GRID)


def write(tmp_path, text, name='data.csv'):
    path = tmp_path / name
    path.write_text(text)
    return path


# -- the example files and the truth they recover -----------------------------------------------

def test_examples_are_what_the_generator_writes(tmp_path):
    spec = importlib.util.spec_from_file_location(
        'make_calibration_examples', REPO / 'tools' / 'make_calibration_examples.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    paths = module.write_examples(tmp_path)
    assert sorted(p.name for p in paths) == sorted(p.name for p in EXAMPLES.glob('*.csv'))
    for path in paths:
        assert path.read_bytes() == (EXAMPLES / path.name).read_bytes(), path.name


@pytest.mark.parametrize('sensor', SENSOR_NAMES)
def test_sensor_fit_recovers_the_true_calibration(sensor):
    index = SENSOR_NAMES.index(sensor)
    truth = TRUTH.sensors[index]
    result = calibrate_sensor(sensor_file(sensor), sensor, NOMINAL.sensors[index].gauge_length)
    fit = result.fit.calibration
    assert result.used.all() and result.lengths.size == 330
    assert fit.a0 == pytest.approx(truth.a0, rel=SLOPE_TOLERANCE)
    assert length_error(fit, truth) < LENGTH_TOLERANCE
    # The residuals are the sensor noise (plus the rounding to whole IC, 0.29 IC rms).
    assert 0.85 * SENSOR_NOISE < result.fit.rms < 1.15 * SENSOR_NOISE
    # The calibrated range is the sweep (2019 §IV-A: 95-120 mm; horizontal 75-100 mm).
    expected = (0.075, 0.100) if sensor.startswith('h') else (0.095, 0.120)
    assert (fit.linear_min, fit.linear_max) == pytest.approx(expected)
    # The per-part deviations of the true skin are real: the nominal calibration fails the bound.
    assert length_error(NOMINAL.sensors[index], truth) > 5 * LENGTH_TOLERANCE


@pytest.mark.parametrize('actuator', ACTUATOR_NAMES)
def test_actuator_fit_recovers_the_true_surface(actuator):
    index = ACTUATOR_NAMES.index(actuator)
    truth = TRUTH.actuators[index]
    result = calibrate_actuator(actuator_file(actuator), actuator)
    assert result.used.all() and result.pressures.size == 4 * 121
    assert force_error(result.fit.surface, truth) < FORCE_TOLERANCE
    assert 0.85 * LOAD_NOISE < result.fit.rms < 1.15 * LOAD_NOISE
    assert result.fit.rms < calibrate.PAPER_FORCE_RMS
    surface = result.fit.surface
    assert (surface.length_min, surface.length_max) == pytest.approx((0.080, 0.120))
    assert force_error(NOMINAL.actuators[index], truth) > FORCE_TOLERANCE


def run_calibrate(*args, cwd):
    return subprocess.run(
        [str(executable_path('skin_bringup', 'calibrate')), *map(str, args)], cwd=cwd,
        capture_output=True, text=True, timeout=300, env=os.environ.copy())


def test_calibrate_skin_command_writes_a_skin_that_reads_like_the_truth(tmp_path):
    sensors = [f'{s}={sensor_file(s)}' for s in SENSOR_NAMES]
    actuators = [f'{a}={actuator_file(a)}' for a in ACTUATOR_NAMES]
    done = run_calibrate('skin', '--sensors', *sensors, '--actuators', *actuators,
                         '--name', 'sim_measured', '-o', 'measured.yaml', cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert 'Traceback' not in done.stderr
    out = done.stdout
    for name in (*SENSOR_NAMES, *ACTUATOR_NAMES):
        assert f'{name} from {EXAMPLES}' in out
        plot = tmp_path / f'sim_measured_{name}_fit.png'
        assert plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n', plot
    assert out.count('2018 Table II fits under 1 N rms') == 4
    assert out.count('residuals: rms') == 10
    assert "wrote skin 'sim_measured' to measured.yaml" in out

    path = tmp_path / 'measured.yaml'
    skin = parse_skin(load_yaml(path), str(path))
    assert skin.name == 'sim_measured'
    # Everything not measured comes from the template, which shares them with the true skin.
    for field in ('tab_length', 'sensor_standoff', 'slack', 'stretch', 'i2c'):
        assert getattr(skin, field) == getattr(NOMINAL, field) == getattr(TRUTH, field), field
    for measured, truth in zip(skin.sensors, TRUTH.sensors, strict=True):
        assert length_error(measured, truth) < LENGTH_TOLERANCE
    for measured, truth in zip(skin.actuators, TRUTH.actuators, strict=True):
        assert force_error(measured, truth) < FORCE_TOLERANCE
    # The file says where its numbers came from.
    text = path.read_text()
    assert text.startswith('# Skin sim_measured: calibrated by skin_bringup calibrate')
    assert str(sensor_file('v1')) in text


def test_the_readme_commands_run(tmp_path):
    readme = (REPO / 'skin_bringup' / 'README.md').read_text()
    block = readme.split('**The command.**', 1)[1].split('```sh\n', 1)[1].split('```', 1)[0]
    assert block.startswith('C=skin_bringup/config/calibration\n')
    script = (f'set -e\ncalibrate() {{ {executable_path("skin_bringup", "calibrate")} "$@"; }}\n'
              + block.replace('C=skin_bringup/', f'C={REPO}/skin_bringup/', 1))
    done = subprocess.run(['bash', '-c', script], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300, env=os.environ.copy())
    assert done.returncode == 0, done.stderr
    assert done.stdout.count('wrote skin') == 2
    skin = parse_skin(load_yaml(tmp_path / 'my_skin.yaml'), 'my_skin.yaml')
    assert skin.name == 'my_skin'
    assert (tmp_path / 'my_skin_h2_fit.png').is_file()
    assert (tmp_path / 'sensor_v1_fit.png').is_file()
    # A skin file an experiment can name.
    (tmp_path / 'experiment.yaml').write_text(
        'segments:\n  - name: seg0\n    skin: my_skin.yaml\n    material: smooth_sil_935\n')
    assert load_experiment(tmp_path / 'experiment.yaml').segments[0].skin == skin


def test_one_part_at_a_time_into_one_file(tmp_path, capsys):
    output = tmp_path / 'lab_skin.yaml'
    assert main(['sensor', str(sensor_file('v3')), '--sensor', 'v3', '-o', str(output)]) == 0
    assert main(['actuator', str(actuator_file('a2')), '--actuator', 'a2', '--skin', str(output),
                 '-o', str(output)]) == 0
    out = capsys.readouterr().out
    skin = parse_skin(load_yaml(output), str(output))
    # Named after the file when the template is a preset, and the file's name kept after.
    assert skin.name == 'lab_skin'
    assert length_error(skin.sensors[2], TRUTH.sensors[2]) < LENGTH_TOLERANCE
    assert force_error(skin.actuators[1], TRUTH.actuators[1]) < FORCE_TOLERANCE
    assert skin.sensors[:2] == NOMINAL.sensors[:2] and skin.sensors[3:] == NOMINAL.sensors[3:]
    assert skin.actuators[0] == NOMINAL.actuators[0]
    assert skin.actuators[2:] == NOMINAL.actuators[2:]
    # Plots default to <CSV stem>_fit.png beside the output.
    assert (tmp_path / 'sensor_v3_fit.png').is_file()
    assert (tmp_path / 'actuator_a2_fit.png').is_file()
    assert f'  plot: {tmp_path / "actuator_a2_fit.png"}' in out


def test_without_output_the_fit_is_printed_as_a_fragment(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(['sensor', str(sensor_file('h2')), '--sensor', 'h2', '--no-plot']) == 0
    out = capsys.readouterr().out
    fragment = yaml.safe_load(out.split('nothing written):\n', 1)[1])
    assert list(fragment) == ['sensors'] and list(fragment['sensors']) == ['h2']
    assert fragment['sensors']['h2']['a0'] == pytest.approx(TRUTH.sensors[5].a0,
                                                            rel=SLOPE_TOLERANCE)
    assert list(tmp_path.iterdir()) == []


def test_linear_range_fits_only_the_samples_inside(tmp_path):
    result = calibrate_sensor(sensor_file('v1'), 'v1', 0.080, linear_range=(0.100, 0.115))
    assert int(result.used.sum()) == 7 * 30  # 100, 102.5, ..., 115 mm, 30 readings each
    cal = result.fit.calibration
    assert (cal.linear_min, cal.linear_max) == pytest.approx((0.100, 0.115))
    assert length_error(cal, TRUTH.sensors[0]) < LENGTH_TOLERANCE
    assert main(['sensor', str(sensor_file('v1')), '--sensor', 'v1', '--linear-range', '0.1',
                 '0.115', '--plot', str(tmp_path / 'v1.png')]) == 0
    assert (tmp_path / 'v1.png').is_file()


def test_sensor_columns_named_after_the_sensors(tmp_path):
    path = write(tmp_path, 'length_mm,v1_IC,v2 (IC)\n95,22283,23400\n100,22924,24000\n'
                           '105,23563,24600\n')
    v1 = calibrate_sensor(path, 'v1', 0.080)
    v2 = calibrate_sensor(path, 'v2', 0.080)
    assert v1.fit.calibration.a0 == pytest.approx(128000.0)
    assert v2.fit.calibration.a0 == pytest.approx(120000.0)
    assert v1.passed_over == ('v2 (IC)',)
    with pytest.raises(ConfigError, match=r'line 1: no counts column; expected a counts column '
                                          r'named h1, ic, counts'):
        calibrate_sensor(path, 'h1', 0.066)


def test_vented_rows_are_left_out_and_said(tmp_path, capsys):
    rows = ['pressure_kPa,length_mm,force_N']
    rows += [f'0,{x},0.0' for x in (120, 100)]
    surface = TRUTH.actuators[0]
    rows += [f'{p},{x},{surface.force(p * 1e3, x * MM):.6f}' for p in (69, 103, 138)
             for x in (120, 110, 100, 90)]
    path = write(tmp_path, '\n'.join(rows) + '\n')
    result = calibrate_actuator(path, 'a1')
    assert result.vented == 2 and int(result.used.sum()) == 12
    assert main(['actuator', str(path), '--actuator', 'a1', '--no-plot']) == 0
    assert '2 rows at or below 0 Pa (vented) left out' in capsys.readouterr().out


# -- bad input: exit 2 with the file, the line and the column, never a traceback ----------------

def assert_error_names(err, path, expected):
    assert err.startswith(f'calibrate: error: {path}: ')
    assert err.count('\n') == 1, err  # one line, no traceback
    for part in expected:
        assert part in err, f'{part!r} not in {err!r}'


@pytest.mark.parametrize(('text', 'expected'), [
    ('length_mm,time_s\n95,0\n100,1\n105,2\n', ['line 1: no counts column', "'time_s'"]),
    ('length_furlong,IC\n95,22000\n100,22500\n105,23000\n',
     ["line 1, column 1 ('length_furlong')", "unknown length unit 'furlong'", 'mm']),
    ('length,IC\n95,22000\n100,22500\n105,23000\n',
     ["line 1, column 1 ('length')", 'no unit']),
    ('length_mm,IC\n95,22000\n100,22500\n',
     ['2 samples at 2 lengths', 'at least 3 samples']),
    ('length_mm,IC\n95,22000\n100,abc\n105,23000\n',
     ["line 3, column 2 ('IC')", "expected a number in IC, got 'abc'"]),
    ('length_mm,IC\n95,22000\n100,\n105,23000\n', ["line 3, column 2 ('IC')", 'no value']),
    ('length_mm,IC\n95,22000\n-100,22500\n105,23000\n',
     ["line 3, column 1 ('length_mm')", 'length > 0 mm']),
    ('length_mm,IC\n95,23000\n100,22500\n105,22000\n', ['do not grow with the length']),
    ('time_s,extension_mm,IC\n0,0,22000\n1,5,22500\n2,10,23000\n',
     ["Column 2 ('extension_mm') is a displacement", 'length_mm']),
])
def test_bad_sensor_file(tmp_path, capsys, text, expected):
    path = write(tmp_path, text)
    assert main(['sensor', str(path), '--sensor', 'v1', '--no-plot']) == 2
    assert_error_names(capsys.readouterr().err, path, expected)


@pytest.mark.parametrize(('text', 'expected'), [
    ('pressure_psi,length_mm\n10,100\n', ['line 1: no force column', "'pressure_psi'"]),
    ('pressure_psia,length_mm,force_N\n10,100,5\n',
     ["column 1 ('pressure_psia')", 'absolute pressure']),
    ('pressure_psi,length_mm,force_N\n' + ''.join(f'{p},{x},5\n' for p, x in
                                                   [(10, 90), (10, 100), (15, 90), (15, 100),
                                                    (20, 110)]),
     ['5 samples above 0 Pa', 'at least 6']),
    ('pressure_psi,length_mm,force_N\n' + ''.join(f'15,{x},{x / 10}\n' for x in range(80, 121, 5)),
     ['must vary in both pressure (Pa) and length (m)']),
    ('pressure_psi,length_mm,force_lbf,force_N\n10,100,1,4.4\n',
     ["columns 3 ('force_lbf') and 4 ('force_N') both hold force"]),
])
def test_bad_actuator_file(tmp_path, capsys, text, expected):
    path = write(tmp_path, text)
    assert main(['actuator', str(path), '--actuator', 'a1', '--no-plot']) == 2
    assert_error_names(capsys.readouterr().err, path, expected)


def test_bad_input_through_the_console_script(tmp_path):
    missing = tmp_path / 'gone.csv'
    done = run_calibrate('sensor', missing, '--sensor', 'v1', cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr == (f'calibrate: error: {missing}: cannot read file (No such file or '
                           'directory)\n')
    path = write(tmp_path, 'pressure_psi;length_mm;force_N\n10;100;x\n')
    done = run_calibrate('skin', '--actuators', f'a3={path}', '-o', 'out.yaml', cwd=tmp_path)
    assert done.returncode == 2
    assert f"{path}: line 2, column 3 ('force_N'): expected a number in N, got 'x'" in done.stderr
    assert 'Traceback' not in done.stderr
    assert not (tmp_path / 'out.yaml').exists()


@pytest.mark.parametrize(('args', 'expected'), [
    (['skin', '--sensors', 'v9=a.csv', '-o', 'x.yaml'], "unknown sensor 'v9'"),
    (['skin', '--sensors', 'v1', '-o', 'x.yaml'], "expected sensor=CSV, got 'v1'"),
    (['skin', '--actuators', 'a1=a.csv', 'a1=b.csv', '-o', 'x.yaml'], 'actuator a1 given twice'),
    (['skin', '-o', 'x.yaml'], 'give --sensors'),
    (['sensor', 'a.csv', '--sensor', 'v1', '--linear-range', '0.12', '0.09'],
     '--linear-range: MAX (0.09 m) must exceed MIN (0.12 m)'),
    (['sensor', 'a.csv', '--sensor', 'v1', '--gauge-length', '-1'], 'expected a length > 0 m'),
    (['sensor', 'a.csv', '--sensor', 'v1', '-o', 'nowhere/x.yaml'], "no folder 'nowhere'"),
])
def test_bad_command_lines(tmp_path, capsys, monkeypatch, args, expected):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as done:
        main(args)
    assert done.value.code == 2
    assert expected in capsys.readouterr().err


def test_bad_template_names_the_option(tmp_path, capsys):
    assert main(['sensor', str(sensor_file('v1')), '--sensor', 'v1', '--skin', 'paper_2020',
                 '--no-plot']) == 2
    err = capsys.readouterr().err
    assert 'command line: --skin: unknown preset' in err and 'paper_2019' in err
