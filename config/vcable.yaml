# vcable_ros defaults: every value of the paper (Wu et al., Machines 2023, 11, 710)
# and of interfaces.md.  ROS 2 params format; run a node with
#   ros2 run vcable_ros ik_node --ros-args -r __ns:=/vcable --params-file config/vcable.yaml
# (no node hard-codes its namespace: the launch file and vcable_bringup put them in /vcable)
/**:
  ros__parameters:
    # Geometry (paper 5.1, 5.4): trammel rods m, n; ellipse semi-axes m+n and n.
    preset: paper_text            # paper_text | paper_eq20 | custom
    m: 0.25
    n: 0.25
    center: [0.0, 0.0]
    anchors: [-0.05, 0.0, 0.05, 0.0]        # used when preset is custom
    attachments: [-0.5, 0.0, 0.5, 0.0]      # used when preset is custom
    orientation: tangent          # tangent | rod
    # Motion: one ellipse cycle in 20 s (paper 5.4).
    start_phase: 0.0
    rate_hz: 100.0
    # Winch limits and the setpoint timing: ik_node keeps them, trajectory_node's optimal
    # profile is planned in them (winch_sim_1/2 set their own speed_max, accel_max below).
    length_min: 0.05
    length_max: 1.5
    speed_max: 0.5
    accel_max: 1.0
    jerk_max: .inf                # m/s^3 between setpoints; ik_node keeps none yet (refuses a finite one)
    lookahead: 0.2                # time_from_start: each point is the model at stamp + 0.2 s
    # Cable tensions (docs/model.md 6): platform dynamics and the taut-tension box, for
    # ik_node's tension_check and the optimal profile's taut.
    mass: 1.0                     # kg, at the platform centre
    inertia: 0.02                 # kg m^2 about the platform centre
    gravity: [0.0, 0.0]           # m/s^2, base frame; [0.0, -9.81] for a vertical plane
    tension_min: 1.0              # N: below it a cable is slack
    tension_max: 100.0            # N

/**/trajectory_node:
  ros__parameters:
    period: 20.0
    cycles: 1                     # 0 = until stopped
    profile: smooth               # constant | smooth | optimal (the fastest cycle)
    ramp_time: 2.0
    time_scale: 1.0               # optimal: slows the fastest law uniformly (>= 1)
    taut: false                   # optimal: keep both cables taut, or refuse
    direction: 1
    wait_for_subscribers: 1       # start when someone listens (0: no minimum)
    start_delay: 1.0              # s for late-discovered subscribers (a recorder) to match
    wait_for_ready: true          # start phase at rest until ik_node tracks it (ik_ready)

/**/ik_node:
  ros__parameters:
    autostart: true               # configure and activate at start (docs/lifecycle.md)
    input_timeout: 0.1            # ten phase periods at 100 Hz
    max_phase_age: 0.1            # older (or newer) phases are refused: no backlog replayed
    fault_rejoin: manual          # after a fault stop: manual (the resume service) | auto
    stall_rejoin: auto            # after a stall stop: auto (when phases return) | manual
    catchup_max: 1.5707963267948966  # rad: a larger jump while moving is a fault
    pose_tolerance: 0.001         # m: measured lengths further from every pose are a fault
    require_measured: true        # send nothing until both winch lengths are measured
    tension_check: warn           # off | warn | refuse; refuse stops the default run (24 %
                                  # of its cycle has no taut pair), so warn is the default

/**/mobility_node:
  ros__parameters:
    expected_dof: 1

/**/markers_node:
  ros__parameters:
    marker_rate_hz: 20.0          # the live view (RViz2, Foxglove), not the phase rate
    frame_id: vcable_base         # the base frame O-XY

# The simulated winch drivers, as vcable_bringup and the launch file name them;
# run one alone with `-r __node:=winch_sim_2` to pick its section.
/**/winch_sim_1:
  ros__parameters:
    winch: 1
    speed_max: 0.5
    accel_max: 1.0
    rate_hz: 100.0
    initial_length: -1.0          # m; negative = unknown (starts at its first setpoint)

/**/winch_sim_2:
  ros__parameters:
    winch: 2
    speed_max: 0.5
    accel_max: 1.0
    rate_hz: 100.0
    initial_length: -1.0          # m; negative = unknown (starts at its first setpoint)
