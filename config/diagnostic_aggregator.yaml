# diagnostic_aggregator analyzers for the vcable_ros graph (not a params file of ours):
#   ros2 run diagnostic_aggregator aggregator_node --ros-args \
#     --params-file $(ros2 pkg prefix vcable_ros)/share/vcable_ros/config/diagnostic_aggregator.yaml
# then rqt_robot_monitor shows vcable/Motion, vcable/Winches, vcable/View.  Each status is
# named '<node name>: <task>' (diagnostic_updater's format, vcable_ros/nodes/health.py);
# a winch driver of your own joins Winches when it names its task after its joint
# (cable_1, cable_2), as winch_sim_node does.
analyzers:
  ros__parameters:
    path: vcable
    motion:
      type: diagnostic_aggregator/GenericAnalyzer
      path: Motion
      startswith: ['trajectory_node:', 'ik_node:', 'mobility_node:']
    winches:
      type: diagnostic_aggregator/GenericAnalyzer
      path: Winches
      contains: [': cable_1', ': cable_2']
    view:
      type: diagnostic_aggregator/GenericAnalyzer
      path: View
      startswith: ['markers_node:']
