"""ik_node under a seeded fuzz of 10^4 mixed phase messages over DDS (issue 9, "Proof").

Trajectory phases (the smooth profile at the publishing time) mixed with random finite
phases, jumps, NaN/inf, wrong shapes, stale and old stamps, published in batches as fast
as the node takes them.  Every setpoint the probe receives keeps the stream rules (0
pointwise, 0 between points); /diagnostics counts each message-level refusal exactly as
sent; at the end the node (rejoin: auto) is alive and tracks a clean trajectory.
"""

import math

import numpy as np
from rclpy.parameter import Parameter

from support.ros import Probe, activated, assert_stream_kept, stamp_msg
from vcable_ros.contract import CABLE_SETPOINTS, PHASE_JOINT
from vcable_ros.nodes.common import trajectory_msg
from vcable_ros.nodes.ik import IkNode
from vcable_ros.profiles import PhaseProfile

MESSAGES = 10_000
BATCH = 50
PROFILE = PhaseProfile(period=20.0, cycles=0, profile='smooth', ramp_time=2.0)
# Message-level refusals: the fuzz knows how many of each it sent.
EXACT = ('shape', 'non_finite', 'stamp_age', 'stale_stamp')


def test_ten_thousand_mixed_messages(session):
    rng = np.random.default_rng(10)
    ik = activated(session, IkNode(context=session.context, parameter_overrides=[
        Parameter('fault_rejoin', value='auto'), Parameter('require_measured', value=False),
        Parameter('input_timeout', value=1.0),
        Parameter('max_phase_age', value=0.5), Parameter('lookahead', value=0.6)]))
    probe = session.add(Probe(session.context))
    session.spin_until(probe.matched, what='probe and ik_node')
    clock = probe.get_clock()
    t0 = clock.now().nanoseconds
    sent = dict.fromkeys(EXACT, 0)
    newest = 0          # the newest stamp of a well-formed, fresh phase sent

    def message():
        nonlocal newest
        now = clock.now().nanoseconds
        stamp = max(now, newest + 1_000)
        alpha, alpha_dot, alpha_ddot = PROFILE.at((stamp - t0) * 1e-9)
        names, points, kind = [PHASE_JOINT], 1, None
        choice = rng.random()
        if choice < 0.08:
            alpha, alpha_dot, alpha_ddot = rng.uniform(-10, 10), rng.uniform(-2, 2), 0.0
        elif choice < 0.11:
            alpha += rng.uniform(-3, 3)
        elif choice < 0.14:
            alpha, kind = [math.nan, math.inf, -math.inf][rng.integers(3)], 'non_finite'
        elif choice < 0.17:
            names, kind = [['phase'], [PHASE_JOINT, 'extra'], []][rng.integers(3)], 'shape'
        elif choice < 0.19:
            points, kind = [0, 2][rng.integers(2)], 'shape'
        elif choice < 0.22:
            stamp, kind = now - int(rng.uniform(1.0, 5.0) * 1e9), 'stamp_age'
        elif choice < 0.24 and newest:
            stamp, kind = newest - 1_000, 'stale_stamp'
        msg = trajectory_msg(stamp_msg(stamp), names, [alpha], [alpha_dot], [alpha_ddot])
        msg.points = msg.points * points
        if kind is None:
            newest = stamp
        else:
            sent[kind] += 1
        return msg

    for start in range(0, MESSAGES, BATCH):
        for _ in range(BATCH):
            probe.publish_phase(None, msg=message())
        session.spin_until(lambda: ik.counts['phases'] >= start + BATCH, timeout=30.0,
                           what='ik_node to take the batch')
    assert {k: ik.counts[k] for k in EXACT} == sent
    # Alive, and serving: a clean stretch of the trajectory is rejoined and tracked.
    served = ik.counts['setpoints']

    def clean():
        if clock.now().nanoseconds >= probe._stamp + 10_000_000:
            stamp = probe.next_stamp()
            probe.publish_phase(*PROFILE.at((stamp - t0) * 1e-9), stamp=stamp)
        return ik.stream.state.value == 'tracking' and ik.counts['setpoints'] > served + 100
    session.spin_until(clean, timeout=60.0, what='tracking a clean trajectory again')
    session.spin_until(lambda: len(probe.setpoints[CABLE_SETPOINTS]) == ik.counts['setpoints'],
                       what='every setpoint')
    assert_stream_kept(probe)
    session.spin_until(lambda: (probe.latest_diagnostic('ik_node') or {}).get('phases') == str(
        ik.counts['phases']), timeout=5.0, what='/diagnostics with the final counts')
    report = probe.latest_diagnostic('ik_node')
    assert {k: int(report[k]) for k in EXACT} == sent
    assert int(report['phases']) == ik.counts['phases'] >= MESSAGES
