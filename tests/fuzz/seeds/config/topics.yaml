# Topic names and QoS of armangle_node, srs_sim and `armangle demo-targets`.
#
# Names: absolute (/x), relative to the node namespace (x) or private
# (~/x = <namespace>/<node name>/x); `-r from:=to` remaps them. Everything
# that belongs to one arm is relative, so `-r __ns:=/left` moves the whole
# arm (node, simulator, demo targets) into /left; /diagnostics stays
# absolute, as diagnostic_aggregator expects.
# QoS: `reliable` writers here never block: when the send window is full,
# publish fails at once and the sample is counted (publish_failures). Every
# entry says why it was chosen.

armangle_node:
  target_pose:
    name: target_pose
    qos:
      reliability: best_effort
      history_depth: 1
      reason: "only the latest target matters; a best-effort keep-last-1 reader matches any writer and drops a 10 kHz burst in DDS instead of queueing it"
  target_path:
    name: ~/target_path
    qos:
      reliability: reliable
      history_depth: 1
      reason: "nav_msgs/Path announcing the path the target stream will run along; reliable so one large message is never lost and default-QoS publishers (rclpy, rclcpp, nav2) match; volatile, since a transient-local reader would not match a volatile writer; a newer path replaces the older"
  joint_states:
    name: joint_states
    qos:
      reliability: best_effort
      history_depth: 1
      reason: "1 kHz sensor stream, only the latest state is used; best-effort readers match reliable and best-effort joint_state_broadcaster writers"
  commands_float64_multi_array:
    name: forward_position_controller/commands
    qos:
      reliability: reliable
      history_depth: 1
      reason: "ros2_control's forward_command_controller subscribes reliable (a best-effort writer would not match it); keep-last 1 because a newer command supersedes an older one"
  commands_joint_trajectory:
    name: joint_trajectory_controller/joint_trajectory
    qos:
      reliability: reliable
      history_depth: 1
      reason: "joint_trajectory_controller subscribes reliable; each message replaces the previous trajectory, so only the newest matters"
  diagnostics:
    name: /diagnostics
    qos:
      reliability: reliable
      history_depth: 10
      reason: "1 Hz status for diagnostic_aggregator / rqt (reliable subscribers); keep 10 so a short stall loses no report"
  arm_angle:
    name: ~/arm_angle
    qos:
      reliability: reliable
      history_depth: 1
      reason: "telemetry for plots and tests; reliable so default-QoS subscribers (ros2 topic echo, rclpy depth 10) match; latest value only"
  tracking_error:
    name: ~/tracking_error
    qos:
      reliability: reliable
      history_depth: 1
      reason: "telemetry for plots and tests; reliable so default-QoS subscribers match; latest value only"
  manipulability:
    name: ~/manipulability
    qos:
      reliability: reliable
      history_depth: 1
      reason: "telemetry for plots and tests; reliable so default-QoS subscribers match; latest value only"
  null_space_profile:
    name: ~/null_space_profile
    qos:
      reliability: reliable
      history_depth: 1
      reason: "10 Hz profile of mu over the arm angle; reliable so default-QoS subscribers match; a newer profile supersedes"
  markers:
    name: ~/markers
    qos:
      reliability: reliable
      history_depth: 1
      reason: "visualization_msgs/MarkerArray for RViz, whose marker displays subscribe reliable by default (a best-effort writer would not match); keep-last 1 because every array redraws the whole scene (DELETEALL first)"
  clock:
    name: /clock
    qos:
      reliability: best_effort
      history_depth: 1
      reason: "rosgraph_msgs/Clock, subscribed only when use_sim_time is true; best-effort keep-last 1 as rclcpp's ClockQoS: only the newest time matters and it matches any simulator's writer"
  tf:
    name: /tf
    qos:
      reliability: reliable
      history_depth: 100
      reason: "as tf2_ros' listener: reliable matches every tf broadcaster; keep 100 because one publisher per frame sends a message per transform and a burst must not lose a sample the target's stamp falls on"
  tf_static:
    name: /tf_static
    qos:
      reliability: reliable
      durability: transient_local
      history_depth: 100
      reason: "as tf2_ros' listener: transient local so static transforms published before the node started arrive; keep 100 for up to that many static publishers"
  robot_description:
    name: robot_description
    qos:
      reliability: reliable
      durability: transient_local
      history_depth: 1
      reason: "as robot_state_publisher publishes it: reliable + transient local so the node started after the description still gets it; only the latest description counts"

srs_sim:
  commands_float64_multi_array:
    name: forward_position_controller/commands
    qos:
      reliability: best_effort
      history_depth: 1000
      reason: "best-effort matches any writer; depth 1000 (1 s at 1 kHz) so every command reaches the limit checks, which compare consecutive commands, even when the sim loop wakes late"
  commands_joint_trajectory:
    name: joint_trajectory_controller/joint_trajectory
    qos:
      reliability: best_effort
      history_depth: 1000
      reason: "as above: every trajectory command is checked against the limits in order"
  joint_states:
    name: joint_states
    qos:
      reliability: reliable
      history_depth: 1
      reason: "like joint_state_broadcaster: reliable writers match reliable (rclpy default) and best-effort readers; keep-last 1 at 1 kHz"
  diagnostics:
    name: /diagnostics
    qos:
      reliability: reliable
      history_depth: 10
      reason: "1 Hz status for diagnostic_aggregator / rqt; keep 10 so a short stall loses no report"
  limit_violations:
    name: ~/limit_violations
    qos:
      reliability: reliable
      history_depth: 1
      reason: "10 Hz counter for tests; reliable so default-QoS subscribers match; latest value only"

demo_targets:
  target_pose:
    name: target_pose
    qos:
      reliability: reliable
      history_depth: 1
      reason: "matches both reliable and best-effort target readers; only the newest target matters"

tf_publisher:
  tf_static:
    name: /tf_static
    qos:
      reliability: reliable
      durability: transient_local
      history_depth: 1
      reason: "as static_transform_publisher: one message holding every static transform, kept for late joiners (transient local), only the latest counts"
  tf:
    name: /tf
    qos:
      reliability: reliable
      history_depth: 100
      reason: "as tf2_ros' broadcaster: reliable, volatile, keep 100"
