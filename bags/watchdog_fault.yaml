# bags/watchdog_fault: the default cycle, but trajectory_node is killed (SIGKILL) 7 s
# into it, while moving; ik_node stops and holds once the input is quiet for
# input_timeout (0.1 s). The motion
# waits for three subscribers of ellipse_phase (ik_node, markers_node and vcable_record).
# Node sections carry the namespace: rcl matches them against /vcable/<node>.
/**:
  ros__parameters:
    preset: paper_text
    orientation: tangent
    rate_hz: 100.0
/vcable/trajectory_node:
  ros__parameters:
    period: 20.0
    cycles: 1
    profile: smooth
    ramp_time: 2.0
    wait_for_subscribers: 3
/vcable/ik_node:
  ros__parameters:
    length_min: 0.05
    length_max: 1.5
    speed_max: 0.5
    accel_max: 1.0
    input_timeout: 0.1
/vcable/winch_sim_1:
  ros__parameters:
    winch: 1
/vcable/winch_sim_2:
  ros__parameters:
    winch: 2
