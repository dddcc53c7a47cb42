"""Live replay: recorded phases of bags/ go into a running ik_node over DDS, re-stamped on
the node clock and paced as recorded, and every setpoint it sends is the independent
reference model (support.reference_model) at the phase extrapolated to its due time
(1e-12), keeping the stream rules: a regression guard on model, timing contract and node.

Two seconds of each bag's cruise are replayed (the IK node refuses a phase older than
max_phase_age, so a bag's old stamps cannot be sent as recorded).
"""

import numpy as np
import pytest
from rclpy.parameter import Parameter

from support.package_files import ROOT
from support.reference_model import cables
from support.ros import Probe, activated, assert_stream_kept, setpoint_values
from vcable_ros import params
from vcable_ros.bag import reader
from vcable_ros.contract import CABLE_SETPOINTS, PHASE
from vcable_ros.nodes.common import stamp_ns
from vcable_ros.nodes.ik import IkNode
from vcable_ros.params import NODE_SPECS
from vcable_ros.stream import phase_at

SECONDS = 2.0
FROM = 5.0            # s into the recording: the cruise


@pytest.mark.parametrize('name', ['default', 'paper_eq20'])
def test_replayed_phases_give_the_reference_model_at_their_due_time(session, name):
    recorded = reader.read_bag(ROOT / 'bags' / name)
    phases = recorded.trajectories[PHASE]
    config = params.values_from_json(recorded.config['parameters'])
    stamps = phases.stamp_ns - phases.stamp_ns[0]
    chosen = np.flatnonzero((stamps >= FROM * 1e9) & (stamps < (FROM + SECONDS) * 1e9))
    wide = {'max_phase_age': 0.25, 'lookahead': 0.3, 'input_timeout': 0.28,
            'require_measured': False}
    ik = activated(session, IkNode(context=session.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in {**config, **wide}.items()
        if k in NODE_SPECS['ik_node']]))
    probe = session.add(Probe(session.context))
    session.spin_until(probe.matched, what='probe and ik_node')
    t0, first = probe.get_clock().now().nanoseconds, int(phases.stamp_ns[chosen[0]])
    sent = {}

    def replay_due():
        """Publish the recorded phases whose time (relative to the first) has come."""
        now = probe.get_clock().now().nanoseconds
        for k in chosen[len(sent):]:
            stamp = t0 + int(phases.stamp_ns[k]) - first
            if stamp > now:
                break
            sent[probe.publish_phase(phases.positions[k, 0], phases.velocities[k, 0],
                                     phases.accelerations[k, 0], stamp=stamp)] = k
        return len(sent) == len(chosen)
    session.spin_until(replay_due, timeout=SECONDS + 20.0, what='the replay')
    session.spin_until(lambda: len(probe.setpoints[CABLE_SETPOINTS]) >= len(chosen),
                       what='a setpoint for every phase')
    assert ik.counts['setpoints'] == len(chosen) and ik.stream.state.value == 'tracking'
    geometry = recorded.config['geometry']
    rows = np.array([sent[stamp_ns(m.header.stamp)] for m in probe.setpoints[CABLE_SETPOINTS]])
    due = phase_at(phases.positions[rows, 0], phases.velocities[rows, 0],
                   phases.accelerations[rows, 0], wide['lookahead'])
    lengths, speeds, accels = cables(*due, geometry['anchors'], geometry['attachments'],
                                     geometry['m'], geometry['n'], geometry['orientation'])
    got = np.array([setpoint_values(m) for m in probe.setpoints[CABLE_SETPOINTS]])
    np.testing.assert_allclose(got, np.hstack((lengths, speeds, accels)), rtol=0, atol=1e-12)
    assert_stream_kept(probe, model=ik.stream.model)
