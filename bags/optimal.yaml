# bags/optimal: profile optimal (the fastest rest-to-rest cycle the limits the stream plans
# within allow, jerk-limited at trajectory_node's jerk_max 5 m/s^3; ik_node keeps no jerk
# limit yet: its jerk_max is the default .inf) on the default geometry and limits, 100 Hz,
# one cycle.
# The limits and lookahead are in /**: trajectory_node plans the law in the same values
# ik_node keeps (the winch simulators set their own speed_max and accel_max);
# the motion waits for three subscribers of ellipse_phase (ik_node, markers_node and
# vcable_record).
# Node sections carry the namespace: rcl matches them against /vcable/<node>.
/**:
  ros__parameters:
    preset: paper_text
    orientation: tangent
    rate_hz: 100.0
    length_min: 0.05
    length_max: 1.5
    speed_max: 0.5
    accel_max: 1.0
    lookahead: 0.2
/vcable/trajectory_node:
  ros__parameters:
    profile: optimal
    jerk_max: 5.0
    cycles: 1
    time_scale: 1.0
    wait_for_subscribers: 3
/vcable/ik_node:
  ros__parameters:
    input_timeout: 0.1
/vcable/winch_sim_1:
  ros__parameters:
    winch: 1
/vcable/winch_sim_2:
  ros__parameters:
    winch: 2
