"""The validator's replay of the IK node's tension rule (issue 13): with tension_check
refuse a phase without taut tensions is refused like a limit; warn and off refuse nothing
for it.  On the recorded phases of bags/default."""

import copy
import math

import numpy as np
import pytest

from support.package_files import ROOT
from vcable_ros.bag import reader
from vcable_ros.bag.config import load_config, with_overrides
from vcable_ros.bag.errors import UsageError
from vcable_ros.bag.replay import replay_ik
from vcable_ros.contract import PHASE
from vcable_ros.dynamics import Dynamics, TensionModel
from vcable_ros.kinematics import Geometry
from vcable_ros.stream import PHASE_MAX

BAG = ROOT / 'bags' / 'default'


@pytest.fixture(scope='module')
def recorded():
    bag = reader.read_bag(BAG)
    return bag, bag.trajectories[PHASE]


def slack_rows(phases, lookahead, **dynamics):
    """The phases whose due phase (stamp + lookahead, at constant α̈) has no taut pair."""
    a, v, acc = phases.positions[:, 0], phases.velocities[:, 0], phases.accelerations[:, 0]
    due = (a + (v + 0.5 * acc * lookahead) * lookahead, v + acc * lookahead, acc)
    return ~TensionModel(Geometry(), Dynamics(**dynamics)).batch(*due).feasible


@pytest.mark.parametrize('gravity', [(0.0, 0.0), (0.0, -9.81)])
def test_refuse_refuses_exactly_the_slack_phases(recorded, gravity):
    bag, phases = recorded
    config = with_overrides(load_config(bag), {'tension_check': 'refuse',
                                               'gravity': list(gravity)})
    replay = replay_ik(phases, config)
    slack = slack_rows(phases, config.lookahead, gravity=gravity)
    assert 0.1 < slack.mean() < 0.3
    np.testing.assert_array_equal(replay.accepted, ~slack)
    assert sorted(replay.reasons) == list(np.flatnonzero(slack))
    assert all(why.startswith('tension: no taut cable tensions: F = ')
               for why in replay.reasons.values())


@pytest.mark.parametrize('mode', ['warn', 'off'])
def test_warn_and_off_refuse_nothing_for_tensions(recorded, mode):
    bag, phases = recorded
    config = with_overrides(load_config(bag), {'tension_check': mode})
    replay = replay_ik(phases, config)
    assert replay.accepted.all() and replay.tensions is None
    assert replay_ik(phases, config, tensions=True).tensions.feasible.mean() < 0.9


def test_bad_overrides_are_usage_errors(recorded):
    bag, _ = recorded
    with pytest.raises(UsageError, match='mass'):
        with_overrides(load_config(bag), {'mass': -1.0})
    with pytest.raises(UsageError, match='tension_min'):
        with_overrides(load_config(bag), {'tension_min': 500.0})


def test_phases_beyond_the_phase_bound_are_refused_as_the_node_refuses_them(recorded):
    """Issue 25: |α| beyond stream.PHASE_MAX, at the sample or over the lookahead (a huge
    α̇), and NaN are dropped (the node's phase_range and non_finite): refused, never a
    stop; a phase just within the bound is judged by the limits as any other."""
    bag, phases = recorded
    config = load_config(bag)
    garbage = copy.deepcopy(phases)
    rows = {3: (1e308, 0.0), 4: (-2 * PHASE_MAX, 0.0), 5: (0.5, -1e308), 6: (math.nan, 0.0),
            7: (PHASE_MAX - 1.0, 0.0)}
    for row, (alpha, alpha_dot) in rows.items():
        garbage.positions[row, 0], garbage.velocities[row, 0] = alpha, alpha_dot
    replay = replay_ik(garbage, config)
    assert not replay.accepted[[3, 4, 5, 6]].any() and not replay.may_stop[[3, 4, 5, 6]].any()
    assert [replay.reasons[row].split(':')[0] for row in (3, 4, 5)] == ['phase_range'] * 3
    assert replay.reasons[6] == 'non-finite phase'
    assert 7 not in replay.reasons or replay.reasons[7].startswith('limit')
    others = np.ones(len(phases), bool)
    others[list(rows)] = False
    np.testing.assert_array_equal(replay.accepted[others],
                                  replay_ik(phases, config).accepted[others])
