"""trajectory_node: publishes the ellipse phase (α, α̇, α̈) at rate_hz from the profile.

With wait_for_ready (default), once its listeners are there (start_delay,
wait_for_subscribers) it publishes the start phase at rest and starts the motion
only when the IK node's latched ik_ready is true: the IK node has approached the
start from where the winches are and tracks it, so it serves the first moving
phase whoever else subscribes.

While it waits it says why, every wait_log_period s: for ik_ready, with the IK
node's stream state from its /diagnostics status (the `state` value of the
'setpoints' status of this namespace; published every second by every IK node, so
no service or extra topic is needed), and, when held, the resume service to call.
Its own status is WARN once it has waited for ik_ready longer than ready_warn s.

`profile: optimal` (optimal.py) plays the fastest rest-to-rest law the winch limits allow,
planned from the same geometry, limits, lookahead, rate_hz and dynamics parameters as
ik_node's (config/vcable.yaml gives them in /**): each sample is the law at its due time
(stamp + lookahead) expanded back at constant α̈, so ik_node's extrapolation serves the law
exactly.  A law that cannot be played (off the length limits, no taut law) is refused at
configure with the reason.
"""

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from std_msgs.msg import Bool
from trajectory_msgs.msg import JointTrajectory

from .. import params
from ..contract import DIAGNOSTICS, MINIMUM_QOS, PHASE, READY, RESUME, resolve
from .common import (
    LATCHED_QOS,
    STREAM_QOS,
    SchemaParameters,
    VcableNode,
    duration_parts,
    main_for,
    qos_profile,
)
from .wire import PHASE_LAYOUT, time_parts

# After start_delay, how long to wait for the ellipse_phase subscribers that the graph
# shows to match this publisher (s).
GRAPH_MATCH_TIMEOUT = 2.0
# While waiting, say why every WAIT_LOG_PERIOD s; WARN once ik_ready is READY_WARN s late
# (an approach from where the winches are takes a few seconds).
WAIT_LOG_PERIOD = 2.0
READY_WARN = 5.0
# The IK node's status (its task on /diagnostics) and the value naming its stream state.
IK_TASK = 'setpoints'
# An IK status older than this many report periods is said to be old.
STALE_REPORTS = 3


class TrajectoryNode(VcableNode):
    NODE_NAME = 'trajectory_node'

    def __init__(self, wait_log_period=WAIT_LOG_PERIOD, ready_warn=READY_WARN, **kwargs):
        super().__init__(**kwargs)
        self._pub = self.create_publisher(JointTrajectory, PHASE, STREAM_QOS)
        self._timer = None
        self._profile = None
        self._start_ns = None          # node-clock start of the motion (None: not started)
        self.published = 0
        self.done = False
        self.ik_ready = False
        self.ik_status = None          # (state, monotonic receipt) of the IK node's last status
        self._wait_log_period, self._ready_warn = wait_log_period, ready_warn
        self._ready_since = None       # monotonic start of the wait for ik_ready
        # The IK node's resume service: in the namespace its ik_ready comes from, ours.
        self._resume = resolve(RESUME, self.get_namespace())
        self.create_subscription(Bool, READY, self._on_ready, LATCHED_QOS)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_diagnostics,
                                 qos_profile(MINIMUM_QOS))
        self.parameters = SchemaParameters(self, self.NODE_NAME, self._configure,
                                           check=self._admissible)

    @property
    def moving(self):
        """The motion has started and not ended."""
        return self._start_ns is not None and not self.done

    def _admissible(self, values):
        """A new profile restarts the motion at its start phase: while moving that is a
        jump of the phase, which the IK node would stop for (beyond catchup_max) or chase."""
        if self.moving and params.profile_from(values) != self._profile:
            elapsed_ns = self.get_clock().now().nanoseconds - self._start_ns
            raise params.ParameterError(
                f'a new profile restarts the motion at start_phase, so it changes only at '
                f'rest (moving, {elapsed_ns * 1e-9:.1f} s into the motion at phase '
                f'{self._profile.at_ns(elapsed_ns)[0]:.6f} rad); wait for the motion to end')

    def _configure(self, values):
        """A new profile restarts the motion from its start phase; other changes do not."""
        profile = params.profile_from(values)
        if profile != self._profile:
            self._profile = profile
            self._start_ns = None
            self._ready_since = None
            self._waiting_since = time.monotonic()
            self.done = False
            if profile.profile == 'optimal':
                jerk = values['jerk_max']
                self.get_logger().info(
                    f'optimal profile: {profile.cycles} cycle(s) in {profile.duration:.3f} s '
                    f'at {values["rate_hz"]} Hz (second order {profile.second_order:.3f} s' +
                    (f', jerk-limited ({jerk:g} m/s^3) {profile.fastest:.3f} s'
                     if math.isfinite(jerk) else '') +
                    f', time_scale {profile.time_scale:g}' +
                    (', taut' if profile.taut else '') + ')')
            else:
                self.get_logger().info(
                    f'{profile.profile} profile: {profile.cycles or "endless"} cycle(s) of '
                    f'{profile.period} s at {values["rate_hz"]} Hz' +
                    (f', {profile.duration:.3f} s in all' if profile.cycles else ''))
        self._wait_for = values['wait_for_subscribers']
        self._start_delay = values['start_delay']
        self._wait_for_ready = values['wait_for_ready']
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._timer = None if self.done else self.create_timer(1.0 / values['rate_hz'],
                                                               self._tick)

    def _on_ready(self, msg):
        self.ik_ready = msg.data

    def _on_diagnostics(self, msg):
        namespace = self.get_namespace().rstrip('/')
        for status in msg.status:
            if status.name.endswith(f': {IK_TASK}') and \
                    status.hardware_id.rpartition('/')[0] == namespace:
                state = next((kv.value for kv in status.values if kv.key == 'state'), None)
                if state is not None:
                    self.ik_status = (state, time.monotonic())

    def ik_doing(self):
        """What the IK node does, as its last status says (for the waiting log and status)."""
        if self.ik_status is None:
            return f'no status of an IK node in {self.get_namespace()} on {DIAGNOSTICS} yet'
        state, at = self.ik_status
        age = time.monotonic() - at
        said = (f'ik_node is {state}' if age <= STALE_REPORTS * self.DIAGNOSTICS_PERIOD
                else f'ik_node was {state} {age:.0f} s ago')
        return said + {'held': f': call {self._resume} to rejoin',
                       'tracking': ', but its ik_ready has not come'}.get(state, '')

    def _waiting_for_ready(self):
        now = time.monotonic()
        if self._ready_since is None:
            self._ready_since = now
        if self.due('ready', self._wait_log_period):
            waited = now - self._ready_since
            text = f'waiting {waited:.1f} s for ik_ready: {self.ik_doing()}'
            # (one call site per severity: rclpy refuses two at one)
            if waited > self._ready_warn:
                self.get_logger().warning(text)
            else:
                self.get_logger().info(text)

    def _tick(self):
        now = self.get_clock().now()
        if self._start_ns is None:
            if not self._listeners_ready():
                return
            if self._wait_for_ready and not self.ik_ready:
                # The start phase at rest, for the IK node to approach.
                self._publish(now, 0.0, self._profile.start_rest)
                self._waiting_for_ready()
                return
            self._start_ns = now.nanoseconds
            self._ready_since = None
            self.get_logger().info(f'motion started: {self._pub.get_subscription_count()} '
                                   f'ellipse_phase subscriber(s)' +
                                   (', ik_node ready' if self._wait_for_ready else ''))
        # From integer nanoseconds: an endless motion's phase wraps (profiles.WRAP_TURNS)
        # and keeps its precision however long it runs.
        elapsed_ns = now.nanoseconds - self._start_ns
        t = elapsed_ns * 1e-9
        alpha = self._publish(now, t, self._profile.sample_ns(elapsed_ns))
        if t > self._profile.duration:
            # That sample was the rest after the last cycle: the motion is over.
            self.destroy_timer(self._timer)
            self._timer = None
            self.done = True
            self.get_logger().info(f'motion complete: {self.published} phases, at rest at '
                                   f'{alpha:.6f} rad')

    def _publish(self, now, t, phase):
        """A phase t s into the motion, stamped now."""
        alpha, alpha_dot, alpha_ddot = phase
        self._pub.publish(PHASE_LAYOUT.pack(*time_parts(now.nanoseconds), (alpha,), (alpha_dot,),
                                            (alpha_ddot,), *duration_parts(t)))
        self.published += 1
        return alpha

    def _listeners_ready(self):
        """Start-up delay over, `wait_for_subscribers` matched, and every subscriber the graph
        knows of matched too (given GRAPH_MATCH_TIMEOUT more: one may never match)."""
        waited = time.monotonic() - self._waiting_since
        matched = self._pub.get_subscription_count()
        if waited < self._start_delay:
            return False
        if matched < self._wait_for:
            if self.due('subscribers', self._wait_log_period):
                self.get_logger().info(f'waiting for {self._wait_for} {PHASE} subscriber(s): '
                                       f'{matched} matched')
            return False
        return (matched >= self.count_subscribers(self._pub.topic_name) or
                waited > self._start_delay + GRAPH_MATCH_TIMEOUT)

    def report(self):
        waited = 0.0 if self._ready_since is None else time.monotonic() - self._ready_since
        state = ('done' if self.done else 'running' if self._start_ns is not None else
                 f'waiting {waited:.0f} s for ik_ready: {self.ik_doing()}'
                 if self._ready_since is not None else
                 f'waiting for {self._wait_for} subscriber(s)' +
                 (' and ik_ready' if self._wait_for_ready else ''))
        level = DiagnosticStatus.WARN if waited > self._ready_warn else DiagnosticStatus.OK
        self.publish_diagnostics('phase', level, state,
                                 {'published': self.published,
                                  'rate_hz': self.rate('published', self.published),
                                  'profile': self._profile.profile,
                                  'period': self._profile.period, 'cycles': self._profile.cycles,
                                  'waited_for_ready_s': waited,
                                  'ik_state': self.ik_status[0] if self.ik_status else ''})


def main(args=None):
    return main_for(TrajectoryNode, args)
