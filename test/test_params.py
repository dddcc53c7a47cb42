"""config/vcable.yaml and the parameter schema (issue 2, interfaces.md)."""

import math
from pathlib import Path

import pytest
import yaml

from vcable_ros import params
from vcable_ros.dynamics import Dynamics
from vcable_ros.params import NODE_SPECS, Limits, ParameterError, load_params_file

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'vcable.yaml'
SHARED = ('/**', f'/{params.NAMESPACE}/**')

# Schema -> the node names that run it, and the values an instance fixes for itself.
INSTANCES = {
    'trajectory_node': {'trajectory_node': {}},
    'ik_node': {'ik_node': {}},
    'mobility_node': {'mobility_node': {}},
    'winch_sim_node': {'winch_sim_1': {'winch': 1}, 'winch_sim_2': {'winch': 2}},
    'markers_node': {'markers_node': {}},
}


@pytest.fixture(scope='module')
def document():
    return yaml.safe_load(CONFIG.read_text(encoding='utf-8'))


def own_section(document, name):
    """The section addressed to node `name` (`name`, `/name`, `/**/name`, `/vcable/name`...)."""
    keys = [key for key in document if key == name or key.endswith('/' + name)]
    assert len(keys) <= 1, f'{name} has several sections: {keys}'
    return document[keys[0]]['ros__parameters'] if keys else None


def test_every_schema_is_covered():
    assert set(INSTANCES) == set(NODE_SPECS)


@pytest.mark.parametrize('schema, name', [(s, n) for s, names in INSTANCES.items()
                                          for n in names])
def test_file_gives_every_parameter_its_default(document, schema, name):
    """Each declared parameter is written in the file (shared or own section) with the
    schema default, of the default's type; nothing unknown."""
    shared = {}
    for key in SHARED:
        shared.update((document.get(key) or {}).get('ros__parameters', {}))
    own = own_section(document, name)
    assert own is not None, f'config/vcable.yaml has no section for {name}'
    assert set(own) <= set(NODE_SPECS[schema]), set(own) - set(NODE_SPECS[schema])
    mine = {k: v for k, v in shared.items() if k in NODE_SPECS[schema]}
    for parameter, spec in NODE_SPECS[schema].items():
        assert parameter in mine or parameter in own, \
            f'{name}: {parameter} is not in config/vcable.yaml'
        expected = INSTANCES[schema][name].get(parameter, spec.default)
        # Written in both places (e.g. rate_hz), both must hold it: then precedence
        # between /** and the node's section cannot matter.
        for where, values in (('/**', mine), (name, own)):
            if parameter in values:
                assert values[parameter] == expected, (where, parameter)
                assert type(values[parameter]) is type(expected), (where, parameter)
    loaded = load_params_file(CONFIG, schema, name)
    assert loaded == {**params.defaults(schema), **INSTANCES[schema][name]}


def test_shared_section_only_holds_declared_parameters(document):
    declared = set().union(*(set(specs) for specs in NODE_SPECS.values()))
    for key in SHARED:
        section = (document.get(key) or {}).get('ros__parameters', {})
        assert set(section) <= declared, set(section) - declared


def test_defaults_are_the_papers_and_interfaces_md():
    geometry = params.defaults('ik_node')
    assert geometry['m'] == 0.25 and geometry['n'] == 0.25
    assert geometry['preset'] == 'paper_text' and geometry['orientation'] == 'tangent'
    assert geometry['center'] == [0.0, 0.0]
    assert geometry['anchors'] == [-0.05, 0.0, 0.05, 0.0]        # fixed platform 2f = 0.1 m
    assert geometry['attachments'] == [-0.5, 0.0, 0.5, 0.0]      # moving platform 2e = 1.0 m
    g = params.geometry_from(geometry)
    assert g.anchors == ((-0.05, 0.0), (0.05, 0.0))
    assert g.attachments == ((-0.5, 0.0), (0.5, 0.0))
    assert g.semi_axes == (0.5, 0.25)
    assert (geometry['length_min'], geometry['length_max'], geometry['speed_max'],
            geometry['accel_max']) == (0.05, 1.5, 0.5, 1.0)
    motion = params.defaults('trajectory_node')
    assert motion['period'] == 20.0
    assert motion['profile'] in ('constant', 'smooth') and motion['direction'] == 1
    assert motion['start_phase'] == 0.0 and motion['cycles'] == 1
    # input_timeout: ten phase periods at the default rate.
    assert geometry['input_timeout'] == pytest.approx(10.0 / motion['rate_hz'])
    assert params.defaults('mobility_node')['expected_dof'] == 1
    assert Limits() == params.limits_from(geometry)
    # interfaces.md "Tensions from the command line": the same defaults for the node.
    assert params.dynamics_from(geometry) == Dynamics()
    assert Dynamics() == Dynamics(mass=1.0, inertia=0.02, gravity=(0.0, 0.0), tension_min=1.0,
                                  tension_max=100.0)
    assert geometry['tension_check'] == 'warn'


def test_every_spec_is_described_and_its_default_valid():
    for schema, specs in NODE_SPECS.items():
        for name, spec in specs.items():
            assert spec.description, (schema, name)
            assert params.check_value(name, spec, spec.default) == spec.default
        params.validate(schema, params.defaults(schema))


def write(tmp_path, text):
    path = tmp_path / 'params.yaml'
    path.write_text(text, encoding='utf-8')
    return path


def section(node, **values):
    """A file of one section for the node as the graph runs it, /vcable/<node>."""
    return yaml.safe_dump({f'/{params.NAMESPACE}/{node}': {'ros__parameters': values}})


@pytest.mark.parametrize('node, values, words', [
    # wrong type
    ('ik_node', dict(m='abc'), ('m', 'number')),
    ('ik_node', dict(m=True), ('m',)),
    ('ik_node', dict(center=[0.0]), ('center', '2')),
    ('ik_node', dict(anchors=[0.0, 0.0, 'x', 0.0]), ('anchors',)),
    ('ik_node', dict(orientation=3), ('orientation', 'string')),
    ('trajectory_node', dict(cycles=1.5), ('cycles', 'integer')),
    ('trajectory_node', dict(period='20'), ('period',)),
    ('trajectory_node', dict(period=float('nan')), ('period', 'finite')),
    # out of range
    ('trajectory_node', dict(period=-1.0), ('period', '-1.0')),
    ('ik_node', dict(m=20.0), ('m', '20.0')),
    ('ik_node', dict(speed_max=-0.1), ('speed_max',)),
    ('trajectory_node', dict(rate_hz=0.0), ('rate_hz',)),
    # unknown choice
    ('ik_node', dict(orientation='sideways'), ('orientation', 'sideways')),
    ('ik_node', dict(preset='bogus'), ('preset', 'bogus')),
    ('trajectory_node', dict(profile='jerky'), ('profile', 'jerky')),
    ('trajectory_node', dict(direction=2), ('direction',)),
    # values that only fail together
    ('ik_node', dict(length_min=1.5, length_max=1.5), ('length_min', 'length_max')),
    ('ik_node', dict(length_min=2.0), ('length_min', 'length_max')),
    ('trajectory_node', dict(period=1.0, ramp_time=5.0), ('ramp_time',)),
    # the tension parameters (issue 13)
    ('ik_node', dict(mass=-1.0), ('mass', '-1.0')),
    ('ik_node', dict(gravity=[float('nan'), 0.0]), ('gravity', 'finite')),
    ('ik_node', dict(gravity=[0.0]), ('gravity', '2')),
    ('ik_node', dict(tension_min=5.0, tension_max=2.0), ('tension_min', 'tension_max')),
    ('ik_node', dict(tension_check='sometimes'), ('tension_check', 'sometimes')),
    # unknown parameter in a node's own section
    ('ik_node', dict(bogus=1), ('ik_node', 'bogus')),
    ('trajectory_node', dict(peroid=20.0), ('trajectory_node', 'peroid')),
])
def test_invalid_values_are_refused_naming_the_parameter(tmp_path, node, values, words):
    path = write(tmp_path, section(node, **values))
    with pytest.raises(ParameterError) as info:
        load_params_file(path, node)
    assert all(w in str(info.value) for w in words), str(info.value)


def test_validate_refuses_and_changes_nothing():
    values = params.defaults('ik_node')
    before = dict(values)
    with pytest.raises(ParameterError, match='accel_max'):
        params.validate('ik_node', {**values, 'accel_max': -1.0})
    assert values == before


def test_shared_values_apply_only_where_declared(tmp_path):
    text = yaml.safe_dump({'/**': {'ros__parameters': {'period': 10.0, 'm': 0.3}}})
    path = write(tmp_path, text)
    assert load_params_file(path, 'trajectory_node')['period'] == 10.0
    assert load_params_file(path, 'ik_node')['m'] == 0.3
    assert load_params_file(path, 'winch_sim_node')['rate_hz'] == 100.0
    assert load_params_file(path, 'ik_node', 'ik_node') == {**params.defaults('ik_node'),
                                                            'm': 0.3}


def test_use_sim_time_is_allowed(tmp_path):
    path = write(tmp_path, section('ik_node', use_sim_time=False))
    assert load_params_file(path, 'ik_node') == params.defaults('ik_node')


@pytest.mark.parametrize('text, words', [
    ('ik_node: [unclosed\n', ('not valid YAML',)),
    ('ik_node:\n  ros__parameters:\n    m: 0.25\n   n: 0.3\n', ('not valid YAML',)),
    ('- just\n- a list\n', ('must map',)),
    ('ik_node:\n  m: 0.25\n', ('ik_node', 'ros__parameters')),
    ('ik_node:\n  ros__parameters: 3\n', ('ros__parameters',)),
])
def test_malformed_files_are_refused(tmp_path, text, words):
    path = write(tmp_path, text)
    with pytest.raises(ParameterError) as info:
        load_params_file(path, 'ik_node')
    assert all(w in str(info.value) for w in words), str(info.value)
    assert str(path) in str(info.value)


def test_missing_file_is_refused(tmp_path):
    with pytest.raises(ParameterError, match='cannot read params file .*missing.yaml'):
        load_params_file(tmp_path / 'missing.yaml', 'ik_node')


def test_empty_file_gives_defaults(tmp_path):
    assert load_params_file(write(tmp_path, ''), 'ik_node') == params.defaults('ik_node')


def test_custom_preset_uses_the_anchor_parameters(tmp_path):
    path = write(tmp_path, section('ik_node', preset='custom',
                                   anchors=[-0.1, 0.2, 0.1, 0.2], attachments=[-0.3, 0, 0.3, 0]))
    g = params.geometry_from(load_params_file(path, 'ik_node'))
    assert g.anchors == ((-0.1, 0.2), (0.1, 0.2)) and g.attachments == ((-0.3, 0.0), (0.3, 0.0))
    with pytest.raises(ParameterError, match='anchors'):
        load_params_file(write(tmp_path, section('ik_node', preset='custom',
                                                 anchors=[math.inf, 0, 0, 0])), 'ik_node')


def test_limits():
    limits = Limits()
    assert limits.within(0.5, 0.1, 0.1)
    assert not limits.within(float('nan'), 0.0, 0.0)
    assert not limits.within(0.01, 0.0, 0.0) and not limits.within(2.0, 0.0, 0.0)
    assert not limits.within(0.5, -0.6, 0.0) and not limits.within(0.5, 0.0, 1.1)
    assert limits.violation(1, 0.5, 0.1, 0.1) is None
    assert 'length_min' in limits.violation(1, 0.01, 0.0, 0.0)
    assert 'length_max' in limits.violation(2, 2.0, 0.0, 0.0)
    assert 'speed_max' in limits.violation(1, 0.5, 0.6, 0.0)
    assert 'accel_max' in limits.violation(2, 0.5, 0.0, -1.5)
    assert 'non-finite' in limits.violation(1, 0.5, float('inf'), 0.0)
    with pytest.raises(ParameterError, match='length_min'):
        Limits(length_min=1.0, length_max=0.5)


def test_a_double_array_as_rclpy_hands_it_over_is_accepted():
    """rclpy passes double_array parameters as array.array('d'), not lists."""
    import array
    values = params.defaults('ik_node')
    values.update(preset='custom', anchors=array.array('d', [0.5, -0.5, 0.05, 0.0]),
                  center=array.array('d', [0.1, 0.0]))
    checked = params.validate('ik_node', values)
    assert checked['anchors'] == [0.5, -0.5, 0.05, 0.0]
    assert params.geometry_from(checked).anchors == ((0.5, -0.5), (0.05, 0.0))


def test_jerk_max_may_be_inf_the_other_numbers_not(tmp_path):
    """jerk_max .inf turns the limit off: a params file's YAML .inf, or the float inf rclpy
    hands over; NaN, -inf, a number below its range and a string are refused with the
    reason.  A limit that cannot be off stays finite."""
    spec = params.LIMITS['jerk_max']
    assert params.check_value('jerk_max', spec, math.inf) == math.inf
    path = write(tmp_path, '/vcable/ik_node:\n  ros__parameters:\n    jerk_max: .inf\n')
    values = load_params_file(path, 'ik_node')
    assert values['jerk_max'] == math.inf and params.limits_from(values).jerk_max == math.inf
    assert params.defaults('ik_node')['jerk_max'] == Limits().jerk_max == math.inf
    # ik_node keeps no jerk limit yet: a finite one is refused for it, with the reason.
    with pytest.raises(ParameterError, match='the stream keeps no jerk limit yet'):
        params.validate('ik_node', {**params.defaults('ik_node'), 'jerk_max': 5.0})
    for value, reason in ((math.nan, 'jerk_max must be a finite number or .inf, got nan'),
                          (-math.inf, 'jerk_max must be a finite number or .inf, got -inf'),
                          (-1.0, 'jerk_max must be in [0.001, inf], got -1.0'),
                          (0.0, 'jerk_max must be in [0.001, inf], got 0.0'),
                          ('x', "jerk_max must be a finite number or .inf, got 'x'")):
        with pytest.raises(ParameterError) as info:
            params.check_value('jerk_max', spec, value)
        assert str(info.value) == reason
    with pytest.raises(ParameterError, match='speed_max must be a finite number, got inf'):
        params.check_value('speed_max', params.LIMITS['speed_max'], math.inf)
