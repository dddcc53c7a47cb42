"""A stand-in for ros2_control's JointTrajectoryController, for a stream of one-point
trajectories: its ACCEPTANCE RULE and its SINGLE-POINT SAMPLING, re-implemented from the
upstream source.  It is not the controller (ros2_control does not install here): no
hardware interfaces, tolerances, goals, PID, speed scaling or angle wraparound.

Source: github.com/ros-controls/ros2_controllers, tag 4.42.1 (jazzy), directory
joint_trajectory_controller/src/:

- joint_trajectory_controller.cpp
  - L1385-1397 topic_callback: a message that passes validate_trajectory_msg replaces
    the pending one (only the newest counts).
  - L1732-1750 validate_trajectory_msg: with a non-zero header.stamp, a trajectory whose
    stamp + last time_from_start is before now() is rejected (ERROR log).  L1717-1729:
    a non-zero last velocity is rejected unless allow_nonzero_velocity_at_trajectory_end.
  - L273-284 update(): the pending message becomes the current trajectory.
  - L294-320: on its first sample, with interpolate_from_desired_state, the state before
    it is the last command at the time it was commanded (else the measured state now);
    traj_time_ = time; later cycles add the period.
  - L326-328: the command is the sample at traj_time_ + update_period_.
  - L452-453: last_commanded_state_/time_ = that command, this cycle's time.
  - L1208: on activation the last command is the measured state.
- trajectory.cpp
  - L121-131 sample(): a zero stamp starts the trajectory at the first sample time.
  - L143-168: before the first point is due, interpolate from the state before the
    message to the point (interpolate_between_points).
  - L212-240: after the last point is due, the last point itself.
  - L256-410 interpolate_between_points: with positions, velocities and accelerations on
    both ends, the quintic of L365-408 (times clamped to the segment, L282-291).
"""

NS = 1e-9


class TrajectoryControllerStandIn:
    """update_period_ns: the controller's update period; initial: the measured positions
    at activation.  Joint values are tuples, one entry per joint."""

    def __init__(self, update_period_ns, initial, allow_nonzero_velocity_at_trajectory_end=True,
                 interpolate_from_desired_state=True):
        self.period_ns = update_period_ns
        self.from_desired = interpolate_from_desired_state
        self.allow_nonzero_end_velocity = allow_nonzero_velocity_at_trajectory_end
        self.pending = None
        self.current = None
        self.rejected = []
        zeros = tuple(0.0 for _ in initial)
        self.last_command = (tuple(initial), zeros, zeros)   # L1208
        self.last_command_ns = 0

    def receive(self, now_ns, stamp_ns, from_start_ns, positions, velocities, accelerations):
        """topic_callback with validate_trajectory_msg's timing and end-velocity rules."""
        if not self.allow_nonzero_end_velocity and any(abs(v) > 1.1920929e-07
                                                       for v in velocities):
            self.rejected.append((now_ns, stamp_ns, 'nonzero end velocity'))
            return False
        if stamp_ns != 0 and stamp_ns + from_start_ns < now_ns:
            self.rejected.append((now_ns, stamp_ns, 'ends in the past'))
            return False
        self.pending = [stamp_ns, from_start_ns, (tuple(positions), tuple(velocities),
                                                  tuple(accelerations))]
        return True

    def update(self, time_ns):
        """One control cycle: the command it would write (positions, velocities, accels),
        or None before any trajectory."""
        if self.pending is not self.current:
            self.current, self.sampled = self.pending, False
        if self.current is None:
            return None
        if not self.sampled:
            if self.last_command_ns == 0:
                self.last_command_ns = time_ns
            if self.from_desired:
                self.before = (self.last_command_ns, self.last_command)
            else:
                # The measured state now (L311-313), position and velocity state interfaces:
                # here a winch that reached the last command (an ideal one; a real one adds
                # its tracking error); no acceleration interface, so 0 (trajectory.cpp
                # L59-68).
                positions, velocities, accels = self.last_command
                self.before = (time_ns, (positions, velocities, tuple(0.0 for _ in accels)))
            self.traj_ns = time_ns
            if self.current[0] == 0:
                self.current[0] = time_ns     # trajectory.cpp L126-131
            self.sampled = True
        else:
            self.traj_ns += self.period_ns
        command = self._sample(self.traj_ns + self.period_ns)
        if command is not None:
            self.last_command, self.last_command_ns = command, time_ns
        return command

    def _sample(self, t_ns):
        start_ns, from_start_ns, point = self.current
        before_ns, before = self.before
        if t_ns < before_ns:
            return None
        due_ns = start_ns + from_start_ns
        if t_ns >= due_ns:
            return point
        return quintic(before, point, (due_ns - before_ns) * NS, (t_ns - before_ns) * NS)


def quintic(a, b, duration, t):
    """interpolate_between_points, quintic branch (trajectory.cpp L365-408)."""
    if t < 0.0 or t > duration:
        raise ValueError('interpolate_between_points clamps; not used outside the segment')
    T = [duration ** k for k in range(6)]
    out = ([], [], [])
    for p0, v0, a0, p1, v1, a1 in zip(*a, *b):
        c0, c1, c2 = p0, v0, 0.5 * a0
        c3 = (-20 * p0 + 20 * p1 - 3 * a0 * T[2] + a1 * T[2] - 12 * v0 * T[1] - 8 * v1 * T[1]) \
            / (2 * T[3])
        c4 = (30 * p0 - 30 * p1 + 3 * a0 * T[2] - 2 * a1 * T[2] + 16 * v0 * T[1]
              + 14 * v1 * T[1]) / (2 * T[4])
        c5 = (-12 * p0 + 12 * p1 - a0 * T[2] + a1 * T[2] - 6 * v0 * T[1] - 6 * v1 * T[1]) \
            / (2 * T[5])
        out[0].append(c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * c5)))))
        out[1].append(c1 + t * (2 * c2 + t * (3 * c3 + t * (4 * c4 + t * 5 * c5))))
        out[2].append(2 * c2 + t * (6 * c3 + t * (12 * c4 + t * 20 * c5)))
    return tuple(map(tuple, out))
