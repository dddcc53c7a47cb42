"""bags/record_all.py stops every process it started, whatever interrupts a recording: a
start that fails, a Ctrl-C.  Stand-in executables (shell scripts that sleep) replace the
nodes, so no DDS is involved; the children are read from /proc, zombies included (a
process not waited for is still this process's child)."""

import shutil

import pytest

from bags import record_all
from support.package_files import ROOT
from support.processes import children
from vcable_ros import params


@pytest.fixture
def stand_ins(tmp_path, monkeypatch):
    """record_all with its executables in tmp_path/bin (each a `sleep`), its bags in
    tmp_path/bags; returns the bin directory."""
    bin_dir, bags = tmp_path / 'bin', tmp_path / 'bags'
    bin_dir.mkdir()
    bags.mkdir()
    for name in ('vcable_record', 'ik_node', 'markers_node', 'winch_sim_node',
                 'trajectory_node'):
        script = bin_dir / name
        script.write_text('#!/bin/sh\nexec sleep 600\n')
        script.chmod(0o755)
    shutil.copy(ROOT / 'bags' / 'default.yaml', bags)
    monkeypatch.setattr(record_all, 'BIN', bin_dir)
    monkeypatch.setattr(record_all, 'HERE', bags)
    return bin_dir


def test_a_failed_start_stops_every_process_started_before_it(stand_ins, monkeypatch,
                                                               capsys):
    # The fourth start fails: the recorder, ik_node and markers_node are running by then.
    (stand_ins / 'winch_sim_node').unlink()
    started = []
    popen = record_all.subprocess.Popen

    def counting(*args, **kwargs):
        started.append(popen(*args, **kwargs))
        return started[-1]
    monkeypatch.setattr(record_all.subprocess, 'Popen', counting)
    before = children()
    assert record_all.main(['default']) == 1
    assert len(started) == 3
    assert children() == before
    assert all(p.returncode is not None for p in started)
    err = capsys.readouterr().err
    assert err.startswith('record_all: default: cannot start ') and 'winch_sim_node' in err


def test_ctrl_c_while_waiting_for_the_graph_stops_every_process(stand_ins, monkeypatch,
                                                                capsys):
    def interrupted():
        # Every node process is up by now.
        assert len(children() - before) == 5
        raise KeyboardInterrupt
    monkeypatch.setattr(record_all, '_wait_for_graph', interrupted)
    before = children()
    assert record_all.main(['default']) == 130
    assert children() == before
    assert 'interrupted' in capsys.readouterr().err


@pytest.mark.parametrize('name', record_all.BAGS)
def test_every_bags_params_file_loads_for_its_nodes(name):
    """Each bag's params file gives every node of the graph valid values (what record_graph
    reads first: trajectory_node's profile); bags/optimal plays profile optimal in the limits
    and lookahead ik_node keeps, the default ones, its law jerk-limited at 5 m/s³ (ik_node
    keeps no jerk limit yet: .inf)."""
    path = ROOT / 'bags' / record_all.BAGS[name][0]
    values = {node: params.load_params_file(path, schema, node)
              for node, schema in params.GRAPH_NODES.items()}
    profile = params.profile_from(values['trajectory_node'])
    if name == 'optimal':
        assert profile.profile == 'optimal' and profile.duration < 20.0
        assert params.limits_from(values['trajectory_node']) == params.Limits(jerk_max=5.0)
        assert params.limits_from(values['ik_node']) == params.Limits()
        assert profile.lookahead == values['ik_node']['lookahead']
