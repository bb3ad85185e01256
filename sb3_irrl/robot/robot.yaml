# sb3_irrl robot configuration (sb3_irrl.robot.config.RobotConfig); every key is optional.
topics:
  cmd_vel: {name: /cmd_vel, type: Twist, reliability: reliable, durability: volatile, depth: 10}
  odom: {name: /odom, type: Odometry, reliability: best_effort, durability: volatile, depth: 10}
  pose: {name: /mcl_pose, type: PoseWithCovarianceStamped, reliability: best_effort, durability: volatile, depth: 10}
  detections: {name: /dr_spaam_detections, type: PoseArray, reliability: best_effort, durability: volatile, depth: 10}
  goal: {name: /goal_pose, type: PoseStamped, reliability: reliable, durability: volatile, depth: 10}
  markers: {name: /virtual_pedestrians, type: MarkerArray, reliability: reliable, durability: volatile, depth: 10}
  cmd_request: {name: /irrl/cmd_request, type: TwistStamped, reliability: reliable, durability: volatile, depth: 10}
  safety_status: {name: /irrl/safety_status, type: String, reliability: reliable, durability: volatile, depth: 10}
frames:
  map: map
  odom: odom
  base: base_link
  laser: laser
  laser_offset: [0.0, 0.0, 0.0]
  use_tf: true
safety:
  rate_hz: 20.0
  max_speed: 1.0
  max_accel: 4.0
  max_angular: 1.0
  max_angular_accel: 4.0
  command_timeout: 0.35
  rearm_hold: 0.5
  input_timeouts: {pose: 0.3, odom: 0.3, detections: 0.4}
  required_inputs: [pose, odom, detections]
  use_header_stamps: true
  require_subscriber: true
  proximity_stop: 0.0
  spawn_process: true
  stop_repeats: 3
  arena: null
  arena_margin: 20.0
  max_measured_speed: 3.0
  max_measured_angular: 6.0
  max_detection_range: 50.0
episode:
  goal_source: shuttle
  shuttle_points:
  - [0.0, -4.0]
  - [0.0, 4.0]
  start_tolerance: 0.5
  reset_speed: 0.3
  reset_pause_distance: 1.0
  heading_tolerance: 0.1
  settle_speed: 0.05
  reset_timeout: 120.0
  heading_hold_gain: 1.0
  velocity_source: odom
  on_invalid_action: zero
  abort_on_stale: true
hybrid: {n_virtual: 2, human_policy: sfm, cooperative: false, randomize_attributes: false, use_detections: true, detection_radius: 0.3,
  track_gate: 1.0, track_timeout: 0.5, velocity_smoothing: 0.5, roi: null, marker_lifetime: 0.5}
drive: {kinematics: omnidirectional, mode: holonomic, lookahead: 0.3}
sim_robot:
  physics_hz: 50.0
  odom_hz: 50.0
  pose_hz: 20.0
  detections_hz: 10.0
  max_accel: 10.0
  max_angular_accel: 10.0
  cmd_timeout: 0.0
  start: [0.0, -4.0, 1.5707963267948966]
  n_humans: 0
  human_policy: sfm
  cooperative: false
  detection_noise: 0.0
  detection_range: 15.0
  seed: 0
  control_topic: /irrl/sim_robot/control
sim_env: {}
node_name: irrl
