"""The harness's pure helpers: parameter text, domain ranges, socket addresses, the workspace."""

from __future__ import annotations

import pytest

from skin_testing import graph
from skin_testing.workspace import PROFILE, REPO


@pytest.mark.parametrize(('value', 'text'), [
    (True, 'true'),
    (False, 'false'),
    (2.5, '2.5'),
    ('sim', 'sim'),
    (['x', 'y'], "['x','y']"),  # quoted: a bare y would be read as a YAML boolean
    ((1, 2.0), '[1,2.0]'),
    (["it's"], "['it''s']"),
])
def test_parameters_are_written_as_ros_args_read_them(value, text):
    assert graph._param_text(value) == text


def test_each_worker_takes_its_own_share_of_the_domains(monkeypatch):
    monkeypatch.setenv('PYTEST_XDIST_WORKER_COUNT', '3')
    shares = []
    for worker in range(3):
        monkeypatch.setenv('PYTEST_XDIST_WORKER', f'gw{worker}')
        shares.append(graph._worker_range(160, 189))
    assert shares == [(160, 169), (170, 179), (180, 189)]
    monkeypatch.delenv('PYTEST_XDIST_WORKER')
    monkeypatch.delenv('PYTEST_XDIST_WORKER_COUNT')
    assert graph._worker_range(160, 189) == (160, 189)  # without xdist: all of it


def test_a_range_smaller_than_the_workers_is_refused(monkeypatch):
    monkeypatch.setenv('PYTEST_XDIST_WORKER_COUNT', '4')
    monkeypatch.setenv('PYTEST_XDIST_WORKER', 'gw0')
    with pytest.raises(RuntimeError, match='too small for 4 workers'):
        graph._worker_range(10, 12)


def test_domain_ids_stay_in_this_workers_range():
    ids = {graph.next_domain_id() for _ in range(200)}
    assert min(ids) >= graph._WORKER_LOW and max(ids) <= graph._WORKER_HIGH
    assert len(ids) == graph._WORKER_HIGH - graph._WORKER_LOW + 1  # it cycles through all


@pytest.mark.parametrize(('field', 'address'), [
    ('0100007F:1F90', '127.0.0.1:8080'),  # /proc/net/udp: IPv4 in host (little-endian) order
    ('00000000:0000', '0.0.0.0:0'),
    ('00000000000000000000000001000000:0035', '[00000000000000000000000000000001]:53'),
])
def test_proc_net_addresses_are_decoded(field, address):
    assert graph._decode_address(field) == address


def test_the_workspace_is_the_checkout_with_its_dds_profile():
    assert (REPO / 'pyproject.toml').is_file()
    assert (REPO / 'skin_testing' / 'package.xml').is_file()
    assert PROFILE.is_file() and 'transport' in PROFILE.read_text().lower()
