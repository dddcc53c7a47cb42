"""The mechanism library against known values, its geometry checked independently, and bad
files."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from vcable_ros.mechanism import MechanismError, analyse, load_mechanism

LIBRARY = Path(__file__).resolve().parent.parent / 'config' / 'mechanisms'
# Textbook values: (M, λ, v, ζ, classic G-K, motion, singular).
KNOWN = {
    'four_bar': (1, 3, 0, 0, -2, '1R', False),
    'double_parallelogram': (1, 3, 1, 0, -6, '1T', False),
    'bennett': (1, 3, 0, 0, -2, '1H', False),
    'sarrus': (1, 1, 0, 0, 0, '1T', False),
    '3rps': (3, 0, 0, 0, 3, '2R1T', False),
    '6ups': (6, 0, 0, 0, 6, '3R3T', False),
    '6sps': (6, 0, 0, 6, 12, '3R3T', False),
    'four_bar_near_change_point': (1, 3, 0, 0, -2, '1R', True),
    'four_bar_change_point': (2, 4, 0, 0, -2, '1R1T', True),   # instantaneous count
    'four_bar_toggle': (1, 3, 0, 0, -2, 'none', True),          # the platform is still
}


def test_the_library_holds_exactly_the_known_mechanisms():
    assert sorted(p.stem for p in LIBRARY.glob('*.yaml')) == sorted(KNOWN)


@pytest.mark.parametrize('stem', sorted(KNOWN))
def test_library_mechanism_has_its_known_values(stem):
    path = LIBRARY / f'{stem}.yaml'
    text = path.read_text()
    assert text.startswith('#') and 'Expected' in text          # the header says what to expect
    assert isinstance(yaml.safe_load(text)['name'], str)
    result = analyse(load_mechanism(path))
    dof, common, redundant, local, classic, motion, singular = KNOWN[stem]
    assert (result['dof'], result['common_constraints'], result['redundant_constraints'],
            result['local_dof'], result['gk_classic'], result['motion'],
            result['singular']) == (dof, common, redundant, local, classic, motion, singular)
    assert result['gk_modified'] == result['dof']
    assert result['constraint_method']['agrees_with_loop_closure']


def test_the_singular_configurations_are_flagged_by_their_gap_and_second_order_test():
    near = analyse(load_mechanism(LIBRARY / 'four_bar_near_change_point.yaml'))
    assert near['singular_values']['smallest_kept'] < 1e-4
    assert any('near-singular' in w for w in near['warnings'])
    exact = analyse(load_mechanism(LIBRARY / 'four_bar_change_point.yaml'))
    assert exact['second_order_residual'] > 1e-3
    assert any('second order' in w for w in exact['warnings'])
    regular = analyse(load_mechanism(LIBRARY / 'four_bar.yaml'))
    assert regular['singular_values']['smallest_kept'] > 0.1 and not regular['warnings']


def _joints(stem):
    return yaml.safe_load((LIBRARY / f'{stem}.yaml').read_text())['joints']


def _common_normal(p1, u1, p2, u2):
    """Distance and angle between two axis lines."""
    u1, u2 = np.array(u1) / np.linalg.norm(u1), np.array(u2) / np.linalg.norm(u2)
    normal = np.cross(u1, u2)
    distance = abs(np.subtract(p2, p1) @ normal) / np.linalg.norm(normal)
    return distance, np.arccos(np.clip(u1 @ u2, -1, 1))


def test_bennett_file_satisfies_bennetts_conditions():
    joints = _joints('bennett')
    links = [_common_normal(joints[i]['point'], joints[i]['axis'],
                            joints[(i + 1) % 4]['point'], joints[(i + 1) % 4]['axis'])
             for i in range(4)]
    (a1, t1), (a2, t2), (a3, t3), (a4, t4) = links
    assert a1 == pytest.approx(a3) and a2 == pytest.approx(a4)
    assert t1 == pytest.approx(t3) and t2 == pytest.approx(t4)
    assert a1 / np.sin(t1) == pytest.approx(a2 / np.sin(t2))
    assert a1 != pytest.approx(a2)                 # not a degenerate (planar or spherical) case


def test_four_bar_files_close_their_loop():
    for stem, lengths in (('four_bar', (0.1, 0.2, 0.12, 0.15)),
                          ('four_bar_near_change_point', (0.04, 0.09, 0.05, 0.1)),
                          ('four_bar_change_point', (0.04, 0.09, 0.05, 0.1)),
                          ('four_bar_toggle', (0.1, 0.35, 0.2, 0.4))):
        points = [np.array(j['point']) for j in _joints(stem)]
        sides = [np.linalg.norm(points[(i + 1) % 4] - points[i]) for i in range(4)]
        assert sides == pytest.approx(lengths, abs=1e-14)


def test_the_toggle_file_has_crank_and_coupler_collinear():
    a, b, c, _ = (np.array(j['point']) for j in _joints('four_bar_toggle'))
    assert np.allclose(np.cross(b - a, c - b), 0, atol=1e-15) and (b - a) @ (c - b) > 0


def test_3rps_legs_lie_in_their_revolute_planes():
    joints = _joints('3rps')
    for r, p, s in zip(joints[0::3], joints[1::3], joints[2::3]):
        leg = np.subtract(s['point'], r['point'])
        assert leg @ np.array(r['axis']) == pytest.approx(0, abs=1e-14)
        assert np.allclose(np.cross(leg, p['axis']), 0, atol=1e-14)


def test_hexapod_legs_join_base_to_platform():
    for stem, lower in (('6ups', 'U'), ('6sps', 'S')):
        joints = _joints(stem)
        assert [j['type'] for j in joints] == [lower, 'P', 'S'] * 6
        platform_points = np.array([j['point'] for j in joints[2::3]])
        base_points = np.array([j['point'] for j in joints[0::3]])
        assert np.ptp(base_points[:, 2]) == 0 and np.all(platform_points[:, 2] > 0.3)


# -- bad input ------------------------------------------------------------------------

GOOD = {'name': 'four_bar', 'ground': 'ground', 'platform': 'coupler', 'joints': [
    {'type': 'R', 'from': 'ground', 'to': 'crank', 'point': [0, 0, 0], 'axis': [0, 0, 1]},
    {'type': 'R', 'from': 'crank', 'to': 'coupler', 'point': [0.05, 0.08, 0], 'axis': [0, 0, 1]},
    {'type': 'R', 'from': 'coupler', 'to': 'rocker', 'point': [0.2, 0.12, 0], 'axis': [0, 0, 1]},
    {'type': 'R', 'from': 'rocker', 'to': 'ground', 'point': [0.15, 0, 0], 'axis': [0, 0, 1]}]}


def _with(joint=None, index=1, **top):
    mechanism = {**GOOD, 'joints': [dict(j) for j in GOOD['joints']], **top}
    if joint is not None:
        mechanism['joints'][index] = joint
    return {k: v for k, v in mechanism.items() if v is not None}


BAD = [
    (_with({'type': 'Q', 'from': 'crank', 'to': 'coupler'}),
     r"joints\[1\]: 'type' must be one of"),
    (_with({**GOOD['joints'][1], 'colour': 'red'}), r"joints\[1\] \(R\): unknown key 'colour'"),
    (_with({**GOOD['joints'][1], 'axis': [0, 0, 0]}),
     r"joints\[1\] \(R\): 'axis' is a zero vector"),
    (_with({**GOOD['joints'][1], 'axis': [0, 1]}),
     r"joints\[1\] \(R\): 'axis' must be a list of 3"),
    (_with({**GOOD['joints'][1], 'point': [0, 'a', 0]}),
     r"joints\[1\] \(R\): 'point' must be a number"),
    (_with({**GOOD['joints'][1], 'point': [0, True, 0]}),
     r"joints\[1\] \(R\): 'point' must be a number"),
    (_with({**GOOD['joints'][1], 'point': [0, float('nan'), 0]}), r"'point' must be finite"),
    (_with({'type': 'R', 'from': 'crank', 'to': 'coupler', 'axis': [0, 0, 1]}),
     r"joints\[1\] \(R\): 'point' is missing"),
    (_with({'type': 'R', 'to': 'coupler', 'point': [0, 0, 0], 'axis': [0, 0, 1]}),
     r"joints\[1\] \(R\): 'from' is missing"),
    (_with({'type': 'R', 'from': 'crank', 'to': 'crank', 'point': [0, 0, 0], 'axis': [0, 0, 1]}),
     r"joints\[1\] \(R\): 'from' and 'to' are the same body"),
    (_with({'type': 'U', 'from': 'crank', 'to': 'coupler', 'point': [0, 0, 0],
            'axes': [[1, 0, 0], [-2, 0, 0]]}), r"joints\[1\] \(U\): 'axes' are parallel"),
    (_with({'type': 'U', 'from': 'crank', 'to': 'coupler', 'point': [0, 0, 0],
            'axes': [[1, 0, 0]]}), r"joints\[1\] \(U\): 'axes' must be a list of two axes"),
    (_with({'type': 'S', 'from': 'crank', 'to': 'coupler', 'point': [0, 0, 0], 'axis': [0, 0, 1]}),
     r"joints\[1\] \(S\): unknown key 'axis'"),
    (_with({'type': 'H', 'from': 'crank', 'to': 'coupler', 'point': [0, 0, 0], 'axis': [0, 0, 1]}),
     r"joints\[1\] \(H\): 'pitch' is missing"),
    (_with({'type': 'H', 'from': 'crank', 'to': 'coupler', 'point': [0, 0, 0], 'axis': [0, 0, 1],
            'pitch': 'fine'}), r"joints\[1\] \(H\): 'pitch' must be a number"),
    (_with({'type': 'R', 'from': 'moon', 'to': 'mars', 'point': [0, 0, 0], 'axis': [0, 0, 1]},
           index=3), r"joints\[3\] \(R\): 'from' body 'moon' is not connected to the ground"),
    (_with(ground=None), r"'ground' is missing"),
    (_with(platform=None), r"'platform' is missing"),
    (_with(platform='tail'), r"'platform': body 'tail' is not used by any joint"),
    (_with(platform='ground'), r"'platform' must differ from 'ground'"),
    (_with(joints=[]), r"'joints' must be a non-empty list"),
    (_with(joints=['R']), r"joints\[0\]: must be a mapping"),
    (_with(colour='red'), r"unknown top-level key 'colour'"),
]


@pytest.mark.parametrize('mechanism, message', BAD, ids=[m for _, m in BAD])
def test_bad_input_gets_one_line_naming_the_joint_and_field(mechanism, message):
    with pytest.raises(MechanismError, match=message) as error:
        load_mechanism(mechanism)
    assert '\n' not in str(error.value)


def test_bad_files_get_one_line(tmp_path):
    missing = tmp_path / 'missing.yaml'
    with pytest.raises(MechanismError, match='cannot read'):
        load_mechanism(missing)
    broken = tmp_path / 'broken.yaml'
    broken.write_text('name: x\njoints: [\n  {type: R\n')
    with pytest.raises(MechanismError, match=r'invalid YAML at line \d+') as error:
        load_mechanism(broken)
    assert '\n' not in str(error.value)
    scalar = tmp_path / 'scalar.yaml'
    scalar.write_text('just text\n')
    with pytest.raises(MechanismError, match='must be a YAML mapping'):
        load_mechanism(scalar)


def test_a_p_joint_needs_no_point_and_a_good_file_loads():
    mechanism = _with({'type': 'P', 'from': 'crank', 'to': 'coupler', 'axis': [1, 0, 0]})
    assert analyse(load_mechanism(mechanism))['dof'] == 1     # an R-P-R-R four-bar
