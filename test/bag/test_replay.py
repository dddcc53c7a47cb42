"""The validator's replay of the IK node's tension rule (issue 13): with tension_check
refuse a phase without taut tensions is refused like a limit; warn and off refuse nothing
for it.  On the recorded phases of bags/default."""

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

BAG = ROOT / 'bags' / 'default'


@pytest.fixture(scope='module')
def recorded():
    bag = reader.read_bag(BAG)
    return bag, bag.trajectories[PHASE]


def slack_rows(phases, **dynamics):
    out = TensionModel(Geometry(), Dynamics(**dynamics)).batch(
        phases.positions[:, 0], phases.velocities[:, 0], phases.accelerations[:, 0])
    return ~out.feasible


@pytest.mark.parametrize('gravity', [(0.0, 0.0), (0.0, -9.81)])
def test_refuse_refuses_exactly_the_slack_phases(recorded, gravity):
    bag, phases = recorded
    config = with_overrides(load_config(bag), {'tension_check': 'refuse',
                                               'gravity': list(gravity)})
    replay = replay_ik(phases, config)
    slack = slack_rows(phases, gravity=gravity)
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
