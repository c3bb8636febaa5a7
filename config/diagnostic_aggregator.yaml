# diagnostic_aggregator analyzers for comanip_node: its statuses ("comanip: balance", "comanip: model",
# ... and "r1/comanip: balance" for a node in the namespace r1) in one group, as rqt_robot_monitor shows
# /diagnostics_agg.
#
#   ros2 run diagnostic_aggregator aggregator_node --ros-args \
#     --params-file $(ros2 pkg prefix comanip_ros)/share/comanip_ros/config/diagnostic_aggregator.yaml
#   ros2 run rqt_robot_monitor rqt_robot_monitor
analyzers:
  ros__parameters:
    path: Robot
    comanip:
      type: diagnostic_aggregator/GenericAnalyzer
      path: Balance (comanip)
      # every node named comanip, in any namespace ("<namespace>/comanip: <task>")
      contains: ['comanip: ']
      # a status not heard of for this long shows as stale
      timeout: 5.0
