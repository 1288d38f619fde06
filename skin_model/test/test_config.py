import re

import pytest
import yaml

from skin_model import config, defaults
from skin_model.config import ConfigError, load_experiment, parse_skin, skin_to_dict

SEGMENT = """\
robot: skin
segments:
  - name: seg0
    skin: {skin}
    material: dragon_skin_10_slow
    radius: {radius}
"""


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def skin_file(tmp_path, edit=None, name='skin.yaml'):
    data = skin_to_dict(defaults.paper_skin())
    if edit is not None:
        edit(data)
    return write(tmp_path, name, yaml.safe_dump(data))


def assert_names(error, *parts):
    message = str(error.value)
    for part in parts:
        assert part in message, f'{part!r} not in {message!r}'


def test_default_experiment_without_a_file():
    for path in (None, ''):
        experiment = load_experiment(path)
        assert experiment.robot == 'skin'
        assert [s.name for s in experiment.segments] == ['seg0']
        assert experiment.segments[0].radius == pytest.approx(0.0175)
        assert experiment.max_pressure == pytest.approx(defaults.MAX_PRESSURE)


def test_good_file_with_a_skin_file_next_to_it(tmp_path):
    skin_file(tmp_path, name='myskin.yaml')
    path = write(tmp_path, 'exp.yaml', SEGMENT.format(skin='myskin.yaml', radius=0.02))
    experiment = load_experiment(path)
    segment = experiment.segment('seg0')
    assert segment.radius == pytest.approx(0.02)
    assert segment.skin == defaults.paper_skin()
    assert segment.bending_stiffness == pytest.approx(defaults.GENERALIZED_STIFFNESS)
    assert experiment.source == str(path)
    with pytest.raises(ValueError, match="segment 'seg9' is not in"):
        experiment.segment('seg9')


def test_skin_round_trips_through_yaml():
    data = yaml.safe_load(yaml.safe_dump(skin_to_dict(defaults.paper_skin())))
    assert parse_skin(data, 'skin.yaml') == defaults.paper_skin()


def test_the_offset_is_derived_unless_the_experiment_sets_one(tmp_path):
    # Absent: derived from the skin's slack and the learned geometry (docs/design.md §5); present:
    # the explicit override in 1/m, e.g. the paper's hardware (2019 §V-A).
    text = SEGMENT.format(skin='paper_2019', radius=0.0175)
    derived = load_experiment(write(tmp_path, 'derived.yaml', text)).segments[0]
    assert derived.curvature_offset is None
    assert derived.offset_at(0.015, 0.080) == pytest.approx(0.0007 / (0.015 * 0.080))
    paper = load_experiment(write(tmp_path, 'paper.yaml', text + '    curvature_offset: 1.5\n'))
    assert paper.segments[0].offset_at(0.015, 0.080) == 1.5


def test_the_skin_slack_is_read_in_m(tmp_path):
    def slack(value):
        def edit(data):
            data['slack'] = value
        return edit

    skin = load_experiment(write(tmp_path, 'exp.yaml', SEGMENT.format(
        skin=skin_file(tmp_path, slack(0.0012)), radius=0.0175))).segments[0].skin
    assert skin.slack == 0.0012
    for bad in (-0.001, 'loose', 0.5):
        path = write(tmp_path, 'bad.yaml', SEGMENT.format(
            skin=skin_file(tmp_path, slack(bad), name='bad_skin.yaml'), radius=0.0175))
        with pytest.raises(ConfigError, match=r'bad_skin\.yaml: slack: expected .*m') as error:
            load_experiment(path)
        assert error.value.field == 'slack'


def test_exponent_notation_is_a_number(tmp_path):
    # SI values are small: 6e-2 N m^2 is the generalized stiffness. YAML 1.1 would read it as text.
    text = SEGMENT.format(skin='paper_2019', radius='1.75e-2') + '    bending_stiffness: 6e-2\n'
    segment = load_experiment(write(tmp_path, 'exp.yaml', text)).segments[0]
    assert segment.bending_stiffness == pytest.approx(0.06)
    assert segment.radius == pytest.approx(0.0175)


def test_malformed_yaml(tmp_path):
    path = write(tmp_path, 'exp.yaml', 'segments: [\n  - name: seg0\n')
    with pytest.raises(ConfigError, match='malformed YAML at line') as error:
        load_experiment(path)
    assert_names(error, str(path))


@pytest.mark.parametrize('text', ['', '- 1\n- 2\n', 'just text\n'])
def test_not_a_mapping(tmp_path, text):
    path = write(tmp_path, 'exp.yaml', text)
    with pytest.raises(ConfigError, match='expected a YAML mapping') as error:
        load_experiment(path)
    assert_names(error, str(path))


def test_a_file_that_is_not_utf8_is_a_config_error(tmp_path):
    path = tmp_path / 'skin.yaml'
    path.write_bytes('name: sk\xefn\n'.encode('latin-1'))
    with pytest.raises(ConfigError, match=r'skin.yaml: not UTF-8 text \(byte 9\)'):
        config.load_yaml(path)


def test_missing_file(tmp_path):
    path = tmp_path / 'nowhere.yaml'
    with pytest.raises(ConfigError, match='cannot read file') as error:
        load_experiment(path)
    assert_names(error, str(path))


@pytest.mark.parametrize(
    'extra, field, unit',
    [
        ('    radius: -0.01\n', 'segments[0].radius', 'm'),
        ("    radius: 'wide'\n", 'segments[0].radius', 'm'),
        ('    radius: .nan\n', 'segments[0].radius', 'm'),
        ('    length: 0\n', 'segments[0].length', 'm'),
        ('    length: true\n', 'segments[0].length', 'm'),
        ('    bending_stiffness: -60\n', 'segments[0].bending_stiffness', 'N m^2'),
        ('    curvature_offset: [1]\n', 'segments[0].curvature_offset', '1/m'),
        ('max_pressure: 800000.0\n', 'max_pressure', 'Pa'),
        ('command_timeout: 0\n', 'command_timeout', 's'),
    ],
)
def test_bad_value_names_file_field_and_unit(tmp_path, extra, field, unit):
    text = SEGMENT.format(skin='paper_2019', radius=0.0175).replace('    radius: 0.0175\n', '')
    text += extra
    path = write(tmp_path, 'exp.yaml', text)
    with pytest.raises(ConfigError) as error:
        load_experiment(path)
    assert_names(error, str(path), field)
    assert re.search(rf'(in|>|>=|<=) [-\d.e]*\s*{re.escape(unit)}\b', str(error.value)), str(
        error.value
    )
    assert error.value.source == str(path)
    assert error.value.field == field


def test_unknown_field(tmp_path):
    text = SEGMENT.format(skin='paper_2019', radius=0.0175) + '    radus: 0.02\n'
    path = write(tmp_path, 'exp.yaml', text)
    with pytest.raises(ConfigError, match='unknown field') as error:
        load_experiment(path)
    assert_names(error, str(path), 'segments[0].radus')


def test_unknown_top_level_field(tmp_path):
    text = SEGMENT.format(skin='paper_2019', radius=0.0175) + 'max_presure: 1e5\n'
    with pytest.raises(ConfigError, match='max_presure: unknown field'):
        load_experiment(write(tmp_path, 'exp.yaml', text))


def test_unknown_preset(tmp_path):
    path = write(tmp_path, 'exp.yaml', SEGMENT.format(skin='paper_2020', radius=0.0175))
    with pytest.raises(ConfigError, match="unknown preset 'paper_2020'") as error:
        load_experiment(path)
    assert_names(error, str(path), 'segments[0].skin', 'paper_2019')


def test_missing_skin_file(tmp_path):
    path = write(tmp_path, 'exp.yaml', SEGMENT.format(skin='gone.yaml', radius=0.0175))
    with pytest.raises(ConfigError, match='no such file') as error:
        load_experiment(path)
    assert_names(error, str(path), 'segments[0].skin', 'gone.yaml')


def test_load_skin_by_preset_name_or_path(tmp_path, monkeypatch):
    assert config.load_skin('paper_2019') == defaults.paper_skin()
    path = skin_file(tmp_path, _set('name', 'mine'))
    assert config.load_skin(str(path)).name == 'mine'
    # Relative paths are taken from base, and without one from the working directory.
    assert config.load_skin('skin.yaml', base=tmp_path).name == 'mine'
    monkeypatch.chdir(tmp_path)
    assert config.load_skin('skin.yaml').name == 'mine'


def test_load_skin_errors_name_the_source_and_field(tmp_path):
    with pytest.raises(ConfigError, match="unknown preset 'paper_2020'") as error:
        config.load_skin('paper_2020', source='command line', field='--skin')
    assert_names(error, 'command line', '--skin', 'paper_2019')
    with pytest.raises(ConfigError, match='no such file') as error:
        config.load_skin('gone.yaml', base=tmp_path, source='command line', field='--skin')
    assert_names(error, '--skin', 'gone.yaml')
    bad = skin_file(tmp_path, _set('sensors', 'v1', 'a0', -1.0))
    with pytest.raises(ConfigError) as error:
        config.load_skin(str(bad))
    assert_names(error, str(bad), 'sensors.v1.a0', 'IC/m')


def _set(*keys_value):
    *keys, value = keys_value

    def edit(data):
        node = data
        for key in keys[:-1]:
            node = node[key]
        node[keys[-1]] = value

    return edit


def _delete(*keys):
    def edit(data):
        node = data
        for key in keys[:-1]:
            node = node[key]
        del node[keys[-1]]

    return edit


@pytest.mark.parametrize(
    'edit, field, unit',
    [
        (_set('sensors', 'v1', 'a0', -3.0), 'sensors.v1.a0', 'IC/m'),
        (_set('sensors', 'v3', 'a1', 'many'), 'sensors.v3.a1', 'IC'),
        (_set('sensors', 'h2', 'gauge_length', 0.0), 'sensors.h2.gauge_length', 'm'),
        (_delete('sensors', 'v2', 'a0'), 'sensors.v2.a0', 'IC/m'),
        (_set('sensors', 'v1', 'linear_max', 0.05), 'sensors.v1', 'm'),
        (_set('actuators', 'a2', 'b1', None), 'actuators.a2.b1', 'N/Pa'),
        (_delete('actuators', 'a4', 'b4'), 'actuators.a4.b4', 'N/m^2'),
        (_set('actuators', 'a3', 'length_min', -0.08), 'actuators.a3.length_min', 'm'),
        (_set('tab_length', -0.0275), 'tab_length', 'm'),
        (_set('stretch', 'ratio', 1.5), 'stretch.ratio', 'm/m'),
    ],
)
def test_bad_calibration_file_names_file_field_and_unit(tmp_path, edit, field, unit):
    skin_path = skin_file(tmp_path, edit)
    experiment = write(tmp_path, 'exp.yaml', SEGMENT.format(skin='skin.yaml', radius=0.0175))
    with pytest.raises(ConfigError) as error:
        load_experiment(experiment)
    # The error is about the calibration file, not the experiment that names it.
    assert error.value.source == str(skin_path)
    assert error.value.field == field
    message = str(error.value)
    assert message.startswith(f'{skin_path}: {field}: '), message
    assert re.search(rf'[\s(]{re.escape(unit)}\b', message), message


def test_unknown_sensor_in_calibration_file(tmp_path):
    skin_path = skin_file(tmp_path, _set('sensors', 'v5', {'a0': 1.0}))
    with pytest.raises(ConfigError, match='sensors.v5: unknown field') as error:
        config.parse_skin(yaml.safe_load(skin_path.read_text()), str(skin_path))
    assert_names(error, str(skin_path))


def test_bad_material_file(tmp_path):
    write(tmp_path, 'mat.yaml', 'name: gel\ndensity: -1000\n')
    text = SEGMENT.format(skin='paper_2019', radius=0.0175).replace(
        'dragon_skin_10_slow', 'mat.yaml'
    )
    with pytest.raises(ConfigError) as error:
        load_experiment(write(tmp_path, 'exp.yaml', text))
    assert_names(error, str(tmp_path / 'mat.yaml'), 'density', 'kg/m^3')


def test_bad_names_and_duplicates(tmp_path):
    text = SEGMENT.format(skin='paper_2019', radius=0.0175).replace('robot: skin', 'robot: Skin!')
    with pytest.raises(ConfigError, match='robot: expected a lower-case ROS name'):
        load_experiment(write(tmp_path, 'a.yaml', text))
    one = SEGMENT.format(skin='paper_2019', radius=0.0175)
    two = one + one.split('segments:\n', 1)[1]
    with pytest.raises(ConfigError, match='segment names must be unique'):
        load_experiment(write(tmp_path, 'b.yaml', two))
    with pytest.raises(ConfigError, match='segments: expected a non-empty list'):
        load_experiment(write(tmp_path, 'c.yaml', 'segments: []\n'))


def test_a_skin_files_sim_mapping_is_the_simulators(tmp_path):
    # A skin file may carry what only the simulator reads under `sim`: the stack passes over it.
    def with_sim(value):
        def edit(data):
            data['sim'] = value
        return edit

    text = SEGMENT.format(skin=skin_file(tmp_path, with_sim({'noise_std': 3.0})), radius=0.0175)
    skin = load_experiment(write(tmp_path, 'exp.yaml', text)).segments[0].skin
    assert skin == defaults.paper_skin()
    bad = SEGMENT.format(skin=skin_file(tmp_path, with_sim(3.0), name='bad.yaml'), radius=0.0175)
    with pytest.raises(ConfigError, match=r'bad\.yaml: sim: expected a mapping'):
        load_experiment(write(tmp_path, 'exp.yaml', bad))


def _without(data, dotted):
    *parents, key = dotted.split('.')
    for parent in parents:
        data = data[int(parent)] if isinstance(data, list) else data[parent]
    del data[key]


@pytest.mark.parametrize('field, expected', [
    ('segments', 'a non-empty list of mappings'),
    ('segments.0.name', 'a lower-case ROS name'),
    ('segments.0.skin', 'a skin preset name (paper_2019), a skin YAML file path or a mapping'),
    ('segments.0.material', 'a material preset name (dragon_skin_10_slow'),
    ('segments.0.skin.name', 'a non-empty string'),
    ('segments.0.skin.sensors', 'a mapping of v1, v2, v3, v4, h1, h2'),
    ('segments.0.skin.sensors.v2', 'a mapping of a0, a1, gauge_length, linear_min, linear_max'),
    ('segments.0.skin.sensors.v2.a0', 'a number in IC/m'),
    ('segments.0.skin.actuators.a3.b3', 'a number in N/(Pa m)'),
    ('segments.0.skin.i2c.regulators', 'a list of 4 integer I2C addresses'),
    ('segments.0.material.density', 'a number in kg/m^3'),
])
def test_every_missing_field_names_its_expected_form_and_unit(tmp_path, field, expected):
    material = {'name': 'clay', 'density': 1800.0}
    data = {'segments': [{'name': 'seg0', 'skin': skin_to_dict(defaults.paper_skin()),
                          'material': material}]}
    _without(data, field)
    path = write(tmp_path, 'exp.yaml', yaml.safe_dump(data))
    with pytest.raises(ConfigError) as error:
        load_experiment(path)
    where = re.sub(r'\.(\d+)', r'[\1]', field)
    assert f'{where}: missing, expected {expected}' in str(error.value)


def test_format_version_is_checked(tmp_path):
    good = load_experiment(write(tmp_path, 'v1.yaml', 'format: 1\n' + SEGMENT.format(
        skin='paper_2019', radius=0.0175)))
    assert good.robot == 'skin'
    path = write(tmp_path, 'v2.yaml', 'format: 2\n' + SEGMENT.format(skin='paper_2019',
                                                                      radius=0.0175))
    with pytest.raises(ConfigError, match='format 1, got 2') as error:
        load_experiment(path)
    assert_names(error, str(path), 'format')


def test_session_section_is_passed_over_untouched(tmp_path):
    text = SEGMENT.format(skin='paper_2019', radius=0.0175) + 'session:\n  seed: 3\n  odd: [1]\n'
    experiment = load_experiment(write(tmp_path, 'exp.yaml', text))
    assert experiment.session == {'seed': 3, 'odd': [1]}
    with pytest.raises(ConfigError, match='session: expected a mapping'):
        load_experiment(write(tmp_path, 'bad.yaml', SEGMENT.format(
            skin='paper_2019', radius=0.0175) + 'session: 3\n'))
