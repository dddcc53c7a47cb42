"""cable_setpoints as a JointTrajectoryController takes them (issue 10, item 2).

ros2_control does not install here, so test/support/jtc_standin.py RE-IMPLEMENTS THE CONTROLLER'S
RULES (its acceptance of a message and its single-point sampling, cited line by line
there); this is not the controller.  The graph runs for real (trajectory_node and ik_node
as processes, over DDS), a probe records every cable_setpoints message with its receipt
time, and the stand-in replays them at a 1 kHz update rate, as configured in the README
(allow_nonzero_velocity_at_trajectory_end: true, interpolate_from_desired_state: true):
none is rejected, and the position it commands at every control tick stays within
a stated tolerance of the model at the time the command is for.
"""

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory

from support.jtc_standin import TrajectoryControllerStandIn
from support.ros import NodeProcess, RosSession, write_params
from vcable_ros.contract import CABLE_SETPOINTS, DIAGNOSTICS, PHASE, resolve
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.nodes.common import STREAM_QOS, stamp_ns
from vcable_ros.profiles import PhaseProfile
from vcable_ros.stream import phase_at

UPDATE_PERIOD_NS = 1_000_000      # a 1 kHz controller
MOTION_SECONDS = 4.0              # the 2 s ramp and 2 s of cruise
LOOKAHEAD = 0.2                   # the default
# The commanded position against the model (m), by phase rate, with
# interpolate_from_desired_state: the phase extrapolation over the lookahead leaves up to
# 0.35 mm on the ramp (extrapolation_error), and the controller adds its own: it restarts
# its quintic at each message from its last command, which it dates one cycle early
# (last_commanded_time_ = time, L452-453, for a command sampled at time + period), so each
# message advances the command one extra cycle towards the point Δ ahead.  Measured on
# ideal_stream: 2.0 mm at 100 Hz, 10.7 mm at 1 kHz (one message per controller cycle).
TOLERANCE = {100.0: 2.5e-3, 1000.0: 12e-3}
# What a live graph may add to the ideal stream: stamp and receipt jitter (m).
JITTER = 1e-3
PROFILE = PhaseProfile(period=20.0, cycles=0, profile='smooth', ramp_time=2.0)


class Recorder(Node):
    """cable_setpoints with their receipt times, and the motion's start from the phases."""

    def __init__(self, context):
        super().__init__('jtc_probe', namespace='vcable', context=context)
        self.setpoints = []
        self.start_ns = None          # the trajectory's t = 0: stamp − time_from_start
        self.last_phase_ns = 0
        self.ik_report = {}
        # The middleware's receipt time (system clock, as now() of the controller): what a
        # controller in its own process sees, whatever this Python probe's lag.
        self.create_subscription(JointTrajectory, CABLE_SETPOINTS, lambda m, info: (
            self.setpoints.append((info['received_timestamp'], m))), STREAM_QOS)
        self.create_subscription(JointTrajectory, PHASE, self._on_phase, STREAM_QOS)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_diagnostics, 50)

    def _on_diagnostics(self, array):
        for status in array.status:
            if status.name.startswith('ik_node:'):
                self.ik_report = {kv.key: kv.value for kv in status.values}

    def _on_phase(self, msg):
        self.last_phase_ns = stamp_ns(msg.header.stamp)
        from_start = stamp_ns(msg.points[0].time_from_start)
        if self.start_ns is None and from_start > 0:
            self.start_ns = self.last_phase_ns - from_start

    def moved(self, seconds):
        return self.start_ns is not None and self.last_phase_ns - self.start_ns > seconds * 1e9


def extrapolation_error(lookahead, model, seconds):
    """The largest |l(phase_at(α(t), Δ)) − l(α(t + Δ))| over the motion's first `seconds`
    (and the Δ before it, at rest): what the timing contract leaves on this profile."""
    worst = 0.0
    for k in range(int((seconds + lookahead) * 1000)):
        t = k * 1e-3 - lookahead
        extrapolated = model.sample(*phase_at(*PROFILE.at(max(t, 0.0)), lookahead))[0:2]
        true = model.sample(*PROFILE.at(t + lookahead))[0:2]
        worst = max(worst, *(abs(a - b) for a, b in zip(extrapolated, true)))
    return worst


def ideal_stream(rate_hz, lookahead, model, latency_ns=2_000_000):
    """The stream the timing contract gives on an idle machine: phases exactly every
    1/rate_hz from a second before the motion (t = 0 at 0 ns), each point received
    `latency_ns` after its stamp."""
    period_ns = int(round(1e9 / rate_hz))
    stream = []
    for k in range(-int(rate_hz), int((MOTION_SECONDS + lookahead) * rate_hz)):
        stamp = k * period_ns
        phase = PROFILE.at(stamp * 1e-9) if k >= 0 else (0.0, 0.0, 0.0)
        values = model.sample(*phase_at(*phase, lookahead))
        stream.append((stamp + latency_ns, stamp, int(lookahead * 1e9), values[0:2],
                       values[2:4], values[4:6]))
    return stream


def replay(stream, start_ns, model):
    """Feed (receipt, stamp, time_from_start, positions, velocities, accelerations) to the
    stand-in, ticking at its update rate: (rejected, ticks, worst |command − model|) over
    the ticks from a second before the motion to the last point's due time."""
    controller = TrajectoryControllerStandIn(UPDATE_PERIOD_NS, stream[0][3])
    worst, ticks, k = 0.0, 0, 0
    tick = stream[0][0]
    end = min(stream[-1][0], stream[-1][1] + stream[-1][2])
    while tick < end:
        while k < len(stream) and stream[k][0] <= tick:
            controller.receive(*stream[k])
            k += 1
        command = controller.update(tick)
        # The command is for the next cycle (traj_time_ + update_period_).
        t = (tick + UPDATE_PERIOD_NS - start_ns) * 1e-9
        if command is not None and t >= -1.0:
            expected = model.sample(*PROFILE.at(max(t, 0.0)))[0:2]
            worst = max(worst, *(abs(c - e) for c, e in zip(command[0], expected)))
            ticks += 1
        tick += UPDATE_PERIOD_NS
    return controller.rejected, ticks, worst


# A message received later than this after its stamp is not the steady stream (s).
STEADY_LATENCY_NS = 10_000_000


def steady_prefix(stream, period_ns):
    """The stream while it arrives steadily: up to the first gap (a point stamped over 1.5
    periods after the previous) or late arrival (STEADY_LATENCY_NS after its stamp).  A
    loaded machine delays or drops phases (the IK node refuses a backlog), and the end is
    a stop: the model is then not what the controller should follow."""
    for k in range(1, len(stream)):
        if (stream[k][1] - stream[k - 1][1] > 1.5 * period_ns
                or stream[k][0] - stream[k][1] > STEADY_LATENCY_NS):
            return stream[:k]
    return stream


@pytest.mark.parametrize('rate_hz', [100.0, 1000.0])
def test_ideal_stream_commanded_within_the_stated_tolerance(rate_hz):
    """The timing contract on an idle machine, as the controller takes it."""
    model = CableModel(Geometry())
    rejected, ticks, worst = replay(ideal_stream(rate_hz, LOOKAHEAD, model), 0, model)
    extrapolation = extrapolation_error(LOOKAHEAD, model, MOTION_SECONDS)
    print(f'JTC stand-in, ideal {rate_hz:g} Hz stream: worst |command - model| {worst:.3e} m '
          f'(the phase extrapolation alone {extrapolation:.3e} m)')
    assert extrapolation <= 4e-4
    assert rejected == [] and ticks > MOTION_SECONDS * 1000
    assert worst <= TOLERANCE[rate_hz]


@pytest.mark.parametrize('rate_hz', [100.0, 1000.0])
def test_a_live_stream_is_accepted_whole_and_followed_like_the_ideal_one(tmp_path, rate_hz):
    params = write_params(tmp_path / 'jtc.yaml', {
        'trajectory_node': {'cycles': 0, 'rate_hz': rate_hz, 'start_delay': 0.5,
                            'wait_for_subscribers': 2},
        'ik_node': {'rate_hz': rate_hz, 'lookahead': LOOKAHEAD, 'max_phase_age': 0.15}})
    session = RosSession()
    recorder = session.add(Recorder(session.context))
    processes = [NodeProcess('ik_node', '--params-file', str(params), log_dir=tmp_path)]
    try:
        # The probe hears ik_node's setpoints before the trajectory starts (the motion
        # waits for ellipse_phase subscribers only).
        session.spin_until(lambda: recorder.count_publishers(resolve(CABLE_SETPOINTS)) >= 1,
                           timeout=20.0, what='ik_node\'s cable_setpoints')
        processes.append(NodeProcess('trajectory_node', '--params-file', str(params),
                                     log_dir=tmp_path))
        session.spin_until(lambda: recorder.moved(MOTION_SECONDS), timeout=60.0,
                           what=f'{MOTION_SECONDS} s of motion')
        processes[1].stop()
        # Without phases ik_node stops and holds: then every setpoint it sent has arrived.
        session.spin_until(lambda: recorder.ik_report.get('state') == 'held' and not any(
            recorder.setpoints[-1][1].points[0].velocities), timeout=30.0,
            what='ik_node to hold and its last point, at rest, to arrive')
    finally:
        logs = [process.stop()[2] for process in processes]
        session.close()
    model = CableModel(Geometry())
    live = [(receipt, stamp_ns(m.header.stamp), stamp_ns(m.points[0].time_from_start),
             *(tuple(getattr(m.points[0], f)) for f in ('positions', 'velocities',
                                                        'accelerations')))
            for receipt, m in recorder.setpoints]
    controller = TrajectoryControllerStandIn(UPDATE_PERIOD_NS, live[0][3])
    for message in live:
        controller.receive(*message)
    steady = steady_prefix(live, int(1e9 / rate_hz))
    _, ticks, worst = replay(steady, recorder.start_ns, model)
    print(f'JTC stand-in, live {rate_hz:g} Hz: {len(live)} messages, '
          f'{len(controller.rejected)} rejected; {ticks} ticks of steady stream, worst '
          f'|command - model| {worst:.3e} m')
    assert live
    # The controller's acceptance is the timing contract: every message received within
    # lookahead of its stamp.  ik_node sends a phase's point within max_phase_age of its
    # stamp, leaving lookahead - max_phase_age (50 ms) for the transport; a machine too
    # loaded for that makes ik_node drop phases too (stamp_age, its log says so).  So: no
    # message rejected unless the node itself reported such a backlog.
    late = [m for m in live if m[0] > m[1] + m[2]]
    assert [(m[0], m[1]) for m in late] == [(r[0], r[1]) for r in controller.rejected]
    if 'stamp_age' not in logs[0]:
        assert controller.rejected == [], logs[0][-2000:]
    # While the stream arrives steadily the controller follows the model as on the ideal
    # stream.
    assert worst <= TOLERANCE[rate_hz] + JITTER, logs[0][-2000:]
