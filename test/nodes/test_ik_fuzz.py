"""ik_node under a seeded fuzz of 10^4 mixed phase messages over DDS (issue 9, "Proof"; issue
25, "Every input path is total").

Trajectory phases (the smooth profile at the publishing time) mixed with random finite
phases, jumps, NaN/inf and huge values (±1e308, alternating signs) and subnormals in every
field, wrong shapes, stale and old stamps, published in batches as fast as the node takes
them, with garbage winch lengths and `resume` calls between the batches.  Every setpoint
the probe receives keeps the stream rules (0 pointwise, 0 between points); /diagnostics
counts each message-level refusal exactly as sent, and no unexpected exception; at the end
the node (rejoin: auto) is alive and tracks a clean trajectory.
"""

import math

import numpy as np
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from support.ros import Probe, activated, assert_stream_kept, stamp_msg
from vcable_ros.contract import CABLE_JOINTS, CABLE_SETPOINTS, PHASE_JOINT, RESUME, STATES
from vcable_ros.nodes.common import STATE_QOS, trajectory_msg
from vcable_ros.nodes.ik import IkNode
from vcable_ros.profiles import PhaseProfile
from vcable_ros.stream import PHASE_MAX

MESSAGES = 10_000
BATCH = 50
PROFILE = PhaseProfile(period=20.0, cycles=0, profile='smooth', ramp_time=2.0)
# Message-level refusals: the fuzz knows how many of each it sent.
EXACT = ('shape', 'non_finite', 'phase_range', 'stamp_age', 'stale_stamp')
NON_FINITE = (math.nan, math.inf, -math.inf)
# Beyond PHASE_MAX as α; as α̇ or α̈, beyond it at the due time (over the lookahead).
HUGE = (1e308, 1.7976931348623157e308, 1e200)
TINY = (5e-324, 1e-310, -5e-324)
# Winch lengths no driver should send: each is judged (dropped, or off every pose).
BAD_LENGTHS = (math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 0.0)


def test_ten_thousand_mixed_messages(session):
    rng = np.random.default_rng(10)
    ik = activated(session, IkNode(context=session.context, parameter_overrides=[
        Parameter('fault_rejoin', value='auto'), Parameter('require_measured', value=False),
        Parameter('input_timeout', value=0.58),
        Parameter('max_phase_age', value=0.5), Parameter('lookahead', value=0.6)]))
    probe = session.add(Probe(session.context))
    session.spin_until(probe.matched, what='probe and ik_node')
    clock = probe.get_clock()
    t0 = clock.now().nanoseconds
    sent = dict.fromkeys(EXACT, 0)
    newest = 0          # the newest stamp of a well-formed, fresh phase sent
    sign = 1            # of the next huge value: they alternate
    burst = 0           # messages left of a run of huge phases (what overflowed)

    def message():
        nonlocal newest, sign, burst
        now = clock.now().nanoseconds
        stamp = max(now, newest + 1_000)
        phase = list(PROFILE.at((stamp - t0) * 1e-9))
        names, points, kind = [PHASE_JOINT], 1, None
        choice, field = rng.random(), rng.integers(3)
        if burst or choice < 0.005:
            burst = burst - 1 if burst else 5
            phase[0], kind, sign = sign * HUGE[0], 'phase_range', -sign
        elif choice < 0.08:
            phase = [rng.uniform(-10, 10), rng.uniform(-2, 2), 0.0]
        elif choice < 0.11:
            phase[0] += rng.uniform(-3, 3)
        elif choice < 0.14:
            phase[field], kind = NON_FINITE[rng.integers(3)], 'non_finite'
        elif choice < 0.17:
            phase[field], kind, sign = sign * HUGE[rng.integers(3)], 'phase_range', -sign
        elif choice < 0.18:
            phase[0], kind, sign = sign * 2 * PHASE_MAX, 'phase_range', -sign
        elif choice < 0.20:
            phase[field] = TINY[rng.integers(3)]
        elif choice < 0.23:
            names, kind = [['phase'], [PHASE_JOINT, 'extra'], []][rng.integers(3)], 'shape'
        elif choice < 0.25:
            points, kind = [0, 2][rng.integers(2)], 'shape'
        elif choice < 0.28:
            stamp, kind = now - int(rng.uniform(1.0, 5.0) * 1e9), 'stamp_age'
        elif choice < 0.30 and newest:
            stamp, kind = newest - 1_000, 'stale_stamp'
        msg = trajectory_msg(stamp_msg(stamp), names, *([value] for value in phase))
        msg.points = msg.points * points
        if kind is None:
            newest = stamp
        else:
            sent[kind] += 1
        return msg

    state_pubs = [probe.create_publisher(JointState, topic, STATE_QOS) for topic in STATES]
    resume = probe.create_client(Trigger, RESUME)
    session.spin_until(resume.service_is_ready, what='the resume service')
    answers = []
    for start in range(0, MESSAGES, BATCH):
        for _ in range(BATCH):
            probe.publish_phase(None, msg=message())
        for i, pub in enumerate(state_pubs):
            pub.publish(JointState(name=[CABLE_JOINTS[i]],
                                   position=[BAD_LENGTHS[rng.integers(len(BAD_LENGTHS))]]))
        if start % (10 * BATCH) == 0:
            answers.append(resume.call_async(Trigger.Request()))
        session.spin_until(lambda: ik.counts['phases'] >= start + BATCH, timeout=30.0,
                           what='ik_node to take the batch')
    assert {k: ik.counts[k] for k in EXACT} == sent
    assert ik.internal_errors == 0
    session.spin_until(lambda: all(answer.done() for answer in answers),
                       what='every resume answered')
    assert answers and all(answer.result() is not None for answer in answers)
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
    assert {k: int(report[k]) for k in EXACT} == sent and report['internal_errors'] == '0'
    assert int(report['phases']) == ik.counts['phases'] >= MESSAGES
