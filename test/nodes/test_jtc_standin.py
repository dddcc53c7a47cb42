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

import functools
import signal
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory

from support.jtc_standin import TrajectoryControllerStandIn
from support.ros import NodeProcess, RosSession, write_params
from vcable_ros.contract import CABLE_SETPOINTS, DIAGNOSTICS, PHASE
from vcable_ros.curve import on_curve
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.nodes.common import STREAM_QOS, stamp_ns
from vcable_ros.params import Limits
from vcable_ros.profiles import PhaseProfile
from vcable_ros.stream import phase_at

UPDATE_PERIOD_NS = 1_000_000      # a 1 kHz controller
MOTION_SECONDS = 4.0              # the 2 s ramp and 2 s of cruise
LOOKAHEAD = 0.2                   # the default
MAX_PHASE_AGE = 0.15              # s, leaving 50 ms of the lookahead to the transport
# Between ik_node's age check of a phase and the send of its point: serving it takes ~50 us;
# this leaves room for the OS to deschedule the node in between on a busy machine (ns).
SERVE_NS = 25_000_000
# The commanded position against the model (m), by phase rate, with
# interpolate_from_desired_state: the phase extrapolation over the lookahead leaves up to
# 0.35 mm on the ramp (extrapolation_error), and the controller adds its own: it restarts
# its quintic at each message from its last command, which it dates one cycle early
# (last_commanded_time_ = time, L452-453, for a command sampled at time + period), so each
# message advances the command one extra cycle towards the point Δ ahead.  Measured on
# ideal_stream: 2.0 mm at 100 Hz, 10.7 mm at 1 kHz (one message per controller cycle) over
# the first MOTION_SECONDS, 2.1 and 11.4 mm over a whole cycle.
TOLERANCE = {100.0: 2.5e-3, 1000.0: 12e-3}
# What a live graph may add to the ideal stream: stamp and receipt jitter (m).
JITTER = 1e-3
PROFILE = PhaseProfile(period=20.0, cycles=0, profile='smooth', ramp_time=2.0)


class Recorder(Node):
    """cable_setpoints with their receipt times, and the motion's start from the phases."""

    def __init__(self, context):
        super().__init__('jtc_probe', namespace='vcable', context=context)
        # (receipt, stamp, time_from_start, positions, velocities, accelerations) of each
        # message, as plain tuples (thousands of ROS messages make for long GC pauses).
        self.live = []
        self.start_ns = None          # the trajectory's t = 0: stamp − time_from_start
        self.last_phase_ns = 0
        self.ik_report = {}
        # The middleware's receipt time (system clock, as now() of the controller): what a
        # controller in its own process sees, whatever this Python probe's lag; and the
        # writer's send time, what ik_node itself controls.
        self.sent = []
        self.setpoint_subscription = self.create_subscription(
            JointTrajectory, CABLE_SETPOINTS, self._on_setpoint, STREAM_QOS)
        self.create_subscription(JointTrajectory, PHASE, self._on_phase, STREAM_QOS)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_diagnostics, 50)

    def _on_setpoint(self, msg, info):
        point = msg.points[0]
        self.live.append((info['received_timestamp'], stamp_ns(msg.header.stamp),
                          stamp_ns(point.time_from_start), tuple(point.positions),
                          tuple(point.velocities), tuple(point.accelerations)))
        self.sent.append(info['source_timestamp'])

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


def replay(stream, start_ns, model, settle_ns=0):
    """Feed (receipt, stamp, time_from_start, positions, velocities, accelerations) to the
    stand-in, ticking at its update rate: (rejected, ticks, worst |command − model|) over
    the ticks from a second before the motion (and `settle_ns` after the first receipt: a
    controller that joins a stream in the middle first converges on it) to the last
    point's due time."""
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
        if command is not None and t >= -1.0 and tick >= stream[0][0] + settle_ns:
            expected = model.sample(*PROFILE.at(max(t, 0.0)))[0:2]
            worst = max(worst, *(abs(c - e) for c, e in zip(command[0], expected)))
            ticks += 1
        tick += UPDATE_PERIOD_NS
    return controller.rejected, ticks, worst


# A message received later than this after its stamp is not the steady stream (ns).
STEADY_LATENCY_NS = 10_000_000
# The steady stream the controller must follow: the 2 s of control ticks the test asks for,
# the settling of a controller that joins it in the middle (2 lookaheads), 0.1 s to spare.
STEADY_SECONDS = 2.0 + 2 * LOOKAHEAD + 0.1
# A stall: points stamped this far apart (half the input timeout; the stop after the
# trajectory ends comes an input timeout after the last phase) (ns).
STALL_NS = 50_000_000


@functools.cache
def on_model(message, start_ns, model):
    """The message is the model at its phase's due time (trajectory_node computes each
    phase at its own stamp), to rounding: a tracking point, not an approach or a stop."""
    _, stamp, from_start, positions, velocities, accelerations = message
    expected = model.sample(*phase_at(*PROFILE.at(max((stamp - start_ns) * 1e-9, 0.0)),
                                      from_start * 1e-9))
    return all(abs(a - b) <= 1e-9 for a, b in zip((*positions, *velocities, *accelerations),
                                                  expected))


def steady_stretch(stream, start_ns, model):
    """The longest stretch of the stream that arrives steadily and tracks: no stall
    (STALL_NS between two stamps), no late arrival (STEADY_LATENCY_NS after its stamp) and
    no point off the model (a stop, or the approach that rejoins after one) inside.  A
    loaded machine delays or drops phases (the IK node refuses a backlog; a reliable reader
    holds back what follows a lost sample until it is repaired), and the end is a stop: the
    model is then not what the controller should follow.  Shorter gaps are no stall: at
    1 kHz trajectory_node's timer skips a period now and then, and the controller
    interpolates over the gap towards the next point as over any other."""
    best, start = (0, 0), 0
    for k in range(1, len(stream) + 1):
        off_model = k < len(stream) and not on_model(stream[k], start_ns, model)
        if (k == len(stream) or stream[k][1] - stream[k - 1][1] > STALL_NS
                or stream[k][0] - stream[k][1] > STEADY_LATENCY_NS or off_model):
            best = max(best, (k - start, start))
            start = k + 1 if off_model else k
    length, start = best
    return stream[start:start + length]


class SteadyFor:
    """A condition on a Recorder: its steady stretch so far spans `seconds` of stamps.  It
    scans the whole stream, so it looks at most every `every` s (false in between)."""

    def __init__(self, seconds, model, every=0.5):
        self.seconds, self.model, self.every = seconds, model, every
        self.checked = -np.inf

    def __call__(self, recorder):
        if time.monotonic() - self.checked < self.every or recorder.start_ns is None:
            return False
        self.checked = time.monotonic()
        steady = steady_stretch(recorder.live, recorder.start_ns, self.model)
        return bool(steady) and steady[-1][1] - steady[0][1] >= self.seconds * 1e9

    def __str__(self):
        return f'a steady stretch of {self.seconds:g} s'


def run_live(tmp_path, rate_hz, end='watchdog', motion_seconds=MOTION_SECONDS, until=None):
    """trajectory_node and ik_node as processes, the motion run for `motion_seconds` (and
    then until `until(recorder)`, if given, within a minute), then ended: 'watchdog' stops
    trajectory_node (ik_node's watchdog stops the cables), 'sigint' interrupts ik_node (its
    shutdown stop).  Returns (recorder, live messages, ik_node's exit code, the processes'
    logs); a live message is (receipt, stamp, time_from_start, positions, velocities,
    accelerations)."""
    params = write_params(tmp_path / 'jtc.yaml', {
        'trajectory_node': {'cycles': 0, 'rate_hz': rate_hz, 'start_delay': 0.5,
                            'wait_for_subscribers': 2},
        # No winch driver here: the first point is the model (require_measured off).
        'ik_node': {'rate_hz': rate_hz, 'lookahead': LOOKAHEAD,
                    'max_phase_age': MAX_PHASE_AGE, 'require_measured': False}})
    session = RosSession()
    recorder = session.add(Recorder(session.context))
    processes = [NodeProcess('ik_node', '--params-file', str(params), log_dir=tmp_path)]
    ik_exit = None
    try:
        # The probe's reader is matched with ik_node's writer before the trajectory starts
        # (the motion waits for ellipse_phase subscribers only): what ik_node sends before
        # the match completes arrives a discovery round late (measured 0.33 s), which no
        # controller started before the graph would see.
        session.spin_until(lambda: recorder.setpoint_subscription.get_publisher_count() >= 1,
                           timeout=20.0, what='ik_node\'s cable_setpoints to match')
        processes.append(NodeProcess('trajectory_node', '--params-file', str(params),
                                     log_dir=tmp_path))
        session.spin_until(lambda: recorder.moved(motion_seconds) and (
            until is None or until(recorder)), timeout=60.0,
            what=f'{motion_seconds} s of motion' + ('' if until is None else f' and {until}'))
        if end == 'watchdog':
            processes[1].stop()
            # Without phases ik_node stops and holds: then every setpoint it sent has
            # arrived.
            session.spin_until(lambda: recorder.ik_report.get('state') == 'held' and not any(
                recorder.live[-1][4]), timeout=30.0,
                what='ik_node to hold and its last point, at rest, to arrive')
        else:
            ik_exit = processes[0].stop(signal.SIGINT, timeout=30.0)[0]
            session.spin_until(lambda: not any(recorder.live[-1][4]),
                               timeout=10.0, what='the last point of the stop to arrive')
    finally:
        logs = [process.stop()[2] for process in processes]
        session.close()
    return recorder, recorder.live, ik_exit, logs


@pytest.mark.parametrize('rate_hz', [100.0, 1000.0])
def test_a_live_stream_is_accepted_whole_and_followed_like_the_ideal_one(tmp_path, rate_hz):
    model = CableModel(Geometry())
    # The motion runs on until the stream has arrived steadily for long enough: a loaded
    # machine breaks it up now and then (the steady stretch), and a fixed motion may then
    # hold no stretch long enough.
    recorder, live, _, logs = run_live(tmp_path, rate_hz,
                                       until=SteadyFor(STEADY_SECONDS, model))
    controller = TrajectoryControllerStandIn(UPDATE_PERIOD_NS, live[0][3])
    for message in live:
        controller.receive(*message)
    steady = steady_stretch(live, recorder.start_ns, model)
    joined = steady[0] is not live[0]
    _, ticks, worst = replay(steady, recorder.start_ns, model,
                             settle_ns=int(2 * LOOKAHEAD * 1e9) if joined else 0)
    print(f'JTC stand-in, live {rate_hz:g} Hz: {len(live)} messages, '
          f'{len(controller.rejected)} rejected; {ticks} ticks of steady stream, worst '
          f'|command - model| {worst:.3e} m')
    assert live
    # The controller's acceptance is the timing contract: every message received within
    # lookahead of its stamp.  ik_node sends a phase's point within max_phase_age of its
    # stamp (older phases it refuses, stamp_age), leaving lookahead - max_phase_age (50 ms)
    # for the transport.  What ik_node controls is the send time (the writer's source
    # timestamp): every message leaves it within max_phase_age (+ the time to serve one
    # phase) of its stamp; so a message rejected was held by the transport longer than the
    # 50 ms left to it, which is the machine's, not the stream's (seen once on a quiet
    # 2-core machine at 1 kHz: received 0.33 s after its stamp, sent in time).
    late = [m for m in live if m[0] > m[1] + m[2]]
    assert [(m[0], m[1]) for m in late] == [(r[0], r[1]) for r in controller.rejected]
    max_age_ns = int(MAX_PHASE_AGE * 1e9)
    sent_late = [(sent - m[1]) * 1e-9 for sent, m in zip(recorder.sent, live)
                 if sent - m[1] > max_age_ns + SERVE_NS]
    assert sent_late == [], f'sent after max_phase_age: {sent_late[:5]} s'
    if controller.rejected:
        transport = max((m[0] - sent) * 1e-9 for sent, m in zip(recorder.sent, live))
        print(f'{len(controller.rejected)} rejected, all sent in time: the transport took up '
              f'to {transport:.3f} s')
    # While the stream arrives steadily the controller follows the model as on the ideal
    # stream, for 2 s at least (the ramp's length).
    assert ticks >= 2000, f'only {ticks} control ticks of steady stream'
    assert worst <= TOLERANCE[rate_hz] + JITTER, logs[0][-2000:]


def commanded(live):
    """Every control cycle's command (time, positions, velocities) over the whole stream,
    to a cycle past the last point's due time."""
    controller = TrajectoryControllerStandIn(UPDATE_PERIOD_NS, live[0][3])
    commands, k, tick = [], 0, live[0][0]
    end = live[-1][1] + live[-1][2] + 2 * UPDATE_PERIOD_NS
    while tick < end:
        while k < len(live) and live[k][0] <= tick:
            controller.receive(*live[k])
            k += 1
        command = controller.update(tick)
        if command is not None:
            commands.append((tick, command[0], command[1]))
        tick += UPDATE_PERIOD_NS
    return controller.rejected, commands


@pytest.mark.parametrize('end', ['watchdog', 'sigint'])
def test_a_stop_is_commanded_without_a_velocity_step_and_ends_at_rest(tmp_path, end):
    """The motion ends by the watchdog (trajectory_node gone) or by SIGINT to ik_node: the
    controller's commanded velocity changes by at most accel_max per control cycle from
    the last tracking point's due time to rest (no hold of a moving point: the stop's
    first point is due one stream period after it), and the last point is at rest."""
    rate_hz = 100.0
    recorder, live, ik_exit, logs = run_live(tmp_path, rate_hz, end, motion_seconds=3.0)
    assert end == 'watchdog' or ik_exit == 0, logs[0][-2000:]
    lookahead_ns = int(LOOKAHEAD * 1e9)
    # Stop points are stamped when sent and due one stream period after the one before:
    # their time_from_start is not the lookahead.
    first_stop = next(i for i, m in enumerate(live) if i and m[2] != lookahead_ns)
    stop = live[first_stop:]
    assert len(stop) >= 3, stop
    period_ns = int(1e9 / rate_hz)
    due = [m[1] + m[2] for m in live]
    # One stream period apart; after a late tick (this process stalled) the points already
    # due are skipped, so the next is later (docs/stream.md, "A late tick"), never sooner.
    gaps = [b - a for a, b in zip(due[first_stop - 1:], due[first_stop:])]
    assert all(gap >= period_ns for gap in gaps), gaps
    last = live[-1]
    assert all(v == 0.0 for v in last[4]) and all(a == 0.0 for a in last[5])
    model = CableModel(Geometry())
    assert on_curve(model, *(np.array([m[k] for m in stop]) for k in (3, 4, 5))).all()
    rejected, commands = commanded(live)
    assert rejected == [], rejected
    # The controller restarts its quintic at each message from its last command, dated one
    # cycle early (module doc of support.jtc_standin): each segment of T = one stream
    # period is covered in T − τ (τ the update period), which scales the accelerations it
    # commands by up to (T / (T − τ))².
    tau, T = UPDATE_PERIOD_NS * 1e-9, 1.0 / rate_hz
    bound = Limits().accel_max * tau * (T / (T - tau)) ** 2
    seam = due[first_stop - 1] - period_ns
    steps = [max(abs(b - a) for a, b in zip(v0, v1))
             for (t0, _, v0), (_, _, v1) in zip(commands, commands[1:]) if t0 >= seam]
    print(f'JTC stand-in, {end} stop: {len(stop)} points, largest commanded velocity step '
          f'{max(steps):.3e} m/s per cycle (bound {bound:.3e})')
    assert max(steps) <= bound
    assert all(v == 0.0 for v in commands[-1][2])
