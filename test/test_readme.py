"""The README's commands and its example client, run as written (what this machine can run)."""

from __future__ import annotations

import re
import shlex

import pytest

from skin_bringup.session import main as session_main
from skin_testing.workspace import REPO

README = (REPO / 'README.md').read_text()


def code_block_after(marker: str) -> str:
    """The fenced block that follows ``marker`` in the README."""
    match = re.search(re.escape(marker) + r'\s*```[a-z]*\n(.*?)```', README, re.S)
    assert match, f'{marker!r} is not followed by a code block in README.md'
    return match.group(1)


def shell_block(heading: str) -> list[str]:
    """The command lines of the first sh block under ``heading``, comments dropped."""
    section = README[README.index(heading):]
    block = re.search(r'```sh\n(.*?)```', section, re.S).group(1)
    return [line.split('  #')[0].strip() for line in block.splitlines() if line.strip()]


def test_every_executable_path_in_the_readme_is_installed():
    paths = set(re.findall(r'install/(\w+)/lib/\1/(\w+)', README))
    assert len(paths) >= 8
    for package, executable in paths:
        path = REPO / 'install' / package / 'lib' / package / executable
        assert path.is_file(), f'README names {path}, which make setup does not install'


def test_every_make_target_in_the_readme_exists():
    makefile = (REPO / 'Makefile').read_text()
    targets = set(re.findall(r'`make (\w+)`', README)) | set(re.findall(r'^make (\w+)', README,
                                                                          re.M))
    assert {'demo', 'test', 'bench', 'paper', 'setup'} <= targets
    for target in targets:
        assert re.search(rf'^{target}:', makefile, re.M), f'no make target {target}'


def test_the_session_commands_check_as_written(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(REPO)
    lines = shell_block('### One experiment, one file')
    assert lines[0].startswith('SESSION=')
    commands = [shlex.split(line)[1:] for line in lines[1:]]
    assert len(commands) == 5
    for args in commands:
        args = [a for a in args if a != '--check']
        try:
            session_main([*args, '--check', '--output', str(tmp_path)])
            code = 0
        except SystemExit as exited:
            code = exited.code
        out = capsys.readouterr().out
        if '--port' in args:  # no Arduino on this machine: refused before anything starts
            assert code == 2 and 'session.driver.port' in out, out
        else:
            assert code in (0, None) and ' nodes: ' in out, out


@pytest.mark.graph
def test_the_example_client_learns_against_the_nodes_started_by_hand(graph, tmp_path):
    for line in shell_block('### One node by hand'):
        executable, *args = shlex.split(line)
        package, name = re.fullmatch(r'install/(\w+)/lib/\1/(\w+)', executable).groups()
        graph.start(package, name, *args, name=name)
    example = tmp_path / 'learn_stiffness.py'
    example.write_text(code_block_after('<!-- example: learn_stiffness -->'))
    client = graph.start_python('example', str(example))
    code = client.popen.wait(180.0)
    graph.processes.remove(client)
    out = client.stdout()
    assert code == 0, out + client.stderr()
    assert re.search(r'^r 17\.\d mm, l 10\d\.\d mm$', out, re.M), out
    assert len(re.findall(r'^step \d/6: ', out, re.M)) == 6, out
    learned = float(re.search(r'^K_b (\d+\.\d) \+/- ', out, re.M).group(1))
    assert 55.0 < learned < 75.0  # the packaged Dragon Skin segment, sim truth 65 kN mm^2
    assert re.search(r'^curvature now \(-?\d+\.\d\d, -?\d+\.\d\d\) 1/m$', out, re.M)


@pytest.mark.graph
def test_the_record_and_play_commands_run_as_written(graph, tmp_path):
    import shutil

    lines = shell_block('### Record and play')
    assert [shlex.split(line)[0].rsplit('/', 1)[-1] for line in lines] == [
        'record', 'info', 'play', 'replay', 'report']
    shutil.copytree(REPO / 'bags' / 'dragon', tmp_path / 'my_bag')
    for line in lines:
        executable, *args = shlex.split(line)
        package, name = re.fullmatch(r'install/(\w+)/lib/\1/(\w+)', executable).groups()
        if name == 'play':
            continue  # plays 35 s of bag in real time: test_bag_graph plays bags into nodes
        if name == 'record':
            # The same command into a fresh name, for one second (SIGINT would stop it too).
            args = [a if a != 'my_bag' else str(tmp_path / 'recorded') for a in args]
            args += ['-d', '1']
        else:
            args = [a.replace('my_bag', str(tmp_path / 'my_bag')) for a in args]
        process = graph.start(package, name, *args, name=name)
        code = process.popen.wait(120.0)
        graph.processes.remove(process)
        assert code == 0, f'{line}: exit {code}\n{process.stdout()}\n{process.stderr()}'
    assert (tmp_path / 'recorded' / 'metadata.yaml').is_file()
    assert (tmp_path / 'my_bag' / 'report' / 'report.md').is_file()
