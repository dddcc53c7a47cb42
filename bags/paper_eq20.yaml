# bags/paper_eq20: preset paper_eq20 (anchors ±0.5 m, attachments ±0.05 m) with the default
# limits, which refuse the phases that bring a cable within length_min of its anchor: the
# first refusal (a fault) stops the cables along the curve and holds them; fault_rejoin
# auto (the default is manual) lets the next valid phase rejoin by an approach along the
# curve, so the bag shows stop, hold and rejoin;
# the motion waits for three subscribers of ellipse_phase (ik_node, markers_node and
# vcable_record).
# Node sections carry the namespace: rcl matches them against /vcable/<node>.
/**:
  ros__parameters:
    preset: paper_eq20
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
    fault_rejoin: auto
/vcable/winch_sim_1:
  ros__parameters:
    winch: 1
/vcable/winch_sim_2:
  ros__parameters:
    winch: 2
