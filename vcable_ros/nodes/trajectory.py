"""trajectory_node: publishes the ellipse phase (α, α̇, α̈) at rate_hz from the profile.

With wait_for_ready (default), once its listeners are there (start_delay,
wait_for_subscribers) it publishes the start phase at rest and starts the motion
only when the IK node's latched ik_ready is true: the IK node has approached the
start from where the winches are and tracks it, so it serves the first moving
phase whoever else subscribes.
"""

import time

from diagnostic_msgs.msg import DiagnosticStatus
from std_msgs.msg import Bool
from trajectory_msgs.msg import JointTrajectory

from .. import params
from ..contract import PHASE, READY
from .common import (
    LATCHED_QOS,
    STREAM_QOS,
    SchemaParameters,
    VcableNode,
    duration_parts,
    main_for,
)
from .wire import PHASE_LAYOUT, time_parts

# After start_delay, how long to wait for the ellipse_phase subscribers that the graph
# shows to match this publisher (s).
GRAPH_MATCH_TIMEOUT = 2.0


class TrajectoryNode(VcableNode):
    NODE_NAME = 'trajectory_node'

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._pub = self.create_publisher(JointTrajectory, PHASE, STREAM_QOS)
        self._timer = None
        self._profile = None
        self.published = 0
        self.done = False
        self.ik_ready = False
        self.create_subscription(Bool, READY, self._on_ready, LATCHED_QOS)
        self.parameters = SchemaParameters(self, self.NODE_NAME, self._configure)

    def _configure(self, values):
        """A new profile restarts the motion from its start phase; other changes do not."""
        profile = params.profile_from(values)
        if profile != self._profile:
            self._profile = profile
            self._start_ns = None
            self._waiting_since = time.monotonic()
            self.done = False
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

    def _tick(self):
        now = self.get_clock().now()
        if self._start_ns is None:
            if not self._listeners_ready():
                return
            if self._wait_for_ready and not self.ik_ready:
                # The start phase at rest, for the IK node to approach.
                self._publish(now, 0.0, (self._profile.start_phase, 0.0, 0.0))
                return
            self._start_ns = now.nanoseconds
            self.get_logger().info(f'motion started: {self._pub.get_subscription_count()} '
                                   f'ellipse_phase subscriber(s)' +
                                   (', ik_node ready' if self._wait_for_ready else ''))
        t = (now.nanoseconds - self._start_ns) * 1e-9
        alpha = self._publish(now, t, self._profile.at(t))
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
        if waited < self._start_delay or matched < self._wait_for:
            return False
        return (matched >= self.count_subscribers(self._pub.topic_name) or
                waited > self._start_delay + GRAPH_MATCH_TIMEOUT)

    def report(self):
        state = ('done' if self.done else 'running' if self._start_ns is not None else
                 f'waiting for {self._wait_for} subscriber(s)' +
                 (' and ik_ready' if self._wait_for_ready else ''))
        self.publish_diagnostics('phase', DiagnosticStatus.OK, state,
                                 {'published': self.published,
                                  'rate_hz': self.rate('published', self.published),
                                  'profile': self._profile.profile,
                                  'period': self._profile.period, 'cycles': self._profile.cycles})


def main(args=None):
    return main_for(TrajectoryNode, args)
