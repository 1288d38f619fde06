import ast
from pathlib import Path

import pytest

from skin_model import defaults
from skin_model.config import ConfigError, ExperimentConfig, load_experiment

CONFIG = Path(__file__).resolve().parent.parent / 'config'


def test_default_file_is_the_packaged_default_experiment():
    from_file = load_experiment(CONFIG / 'default.yaml')
    built_in = ExperimentConfig()
    assert from_file.robot == built_in.robot == 'skin'
    assert from_file.max_pressure == pytest.approx(built_in.max_pressure)
    assert from_file.command_timeout == built_in.command_timeout
    assert from_file.segments == built_in.segments


def test_two_segment_stack_matches_the_2019_stack():
    stack = load_experiment(CONFIG / 'stacks' / 'two_segment.yaml')
    assert [s.name for s in stack.segments] == ['seg0', 'seg1']
    assert stack.segments[0].material == defaults.MATERIALS['smooth_sil_935']
    assert stack.segments[1].material == defaults.MATERIALS['dragon_skin_10_slow']


def test_a_misspelt_field_in_a_stack_file_is_named(tmp_path):
    text = (CONFIG / 'default.yaml').read_text().replace('bending_stiffness', 'bending_stifness')
    path = tmp_path / 'typo.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError, match=r'typo\.yaml: segments\[0\]\.bending_stifness'):
        load_experiment(path)


def test_launch_file_names_installed_executables_only():
    tree = ast.parse((Path(__file__).resolve().parent.parent / 'launch' / 'skin_launch.py')
                     .read_text())
    pairs = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', '') == 'Node':
            kwargs = {k.arg: k.value for k in node.keywords}
            package = ast.literal_eval(kwargs['package'])
            executable = kwargs['executable']
            if isinstance(executable, ast.Constant):
                pairs.add((package, executable.value))
            else:
                pairs.update((package, e) for e in ('estimator', 'learner'))
    assert pairs == {('skin_driver', 'driver'), ('skin_estimation', 'estimator'),
                     ('skin_estimation', 'learner')}
