"""launch/vcable.launch.py names only real console scripts and files that exist.

`launch` is not installable here, so the file is read as Python source: every
`node('<executable>', ...)` call and every path it joins are checked.
"""

import ast
import re
from pathlib import Path

import yaml

from support.package_files import ROOT, executables

LAUNCH = ROOT / 'launch' / 'vcable.launch.py'


def launched_nodes():
    tree = ast.parse(LAUNCH.read_text())
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
             and isinstance(n.func, ast.Name) and n.func.id == 'node']
    return [tuple(ast.literal_eval(a) for a in call.args) for call in calls]


def test_every_launched_executable_is_a_console_script():
    nodes = launched_nodes()
    assert {n[0] for n in nodes} == {'ik_node', 'mobility_node', 'winch_sim_node',
                                     'markers_node', 'trajectory_node'}
    assert {n[0] for n in nodes} <= set(executables())


def test_every_node_name_has_its_section_in_the_params_file():
    params = yaml.safe_load((ROOT / 'config' / 'vcable.yaml').read_text())
    names = {f'/**/{n[1] if len(n) > 1 else n[0]}' for n in launched_nodes()}
    assert names <= set(params), names - set(params)


def test_every_file_the_launch_file_references_exists_and_is_installed():
    source = LAUNCH.read_text()
    joined = re.findall(r"os\.path\.join\(get_package_share_directory\(PACKAGE\), ([^)]*)\)",
                        source)
    assert joined, 'the launch file references no package file'
    setup = (ROOT / 'setup.py').read_text()
    for args in joined:
        relative = Path(*ast.literal_eval(f'({args},)'))
        assert (ROOT / relative).is_file(), relative
        # data_files installs config/*.yaml into share/vcable_ros/config.
        assert f"'{relative.parent.as_posix()}/*{relative.suffix}'" in setup, relative


def test_the_graph_nodes_of_the_params_reader_are_the_launched_ones():
    """params.GRAPH_NODES (the nodes an offline params file must reach one of): name ->
    schema, the executable each runs."""
    from vcable_ros.params import GRAPH_NODES
    assert GRAPH_NODES == {(n[1] if len(n) > 1 else n[0]): n[0] for n in launched_nodes()}
