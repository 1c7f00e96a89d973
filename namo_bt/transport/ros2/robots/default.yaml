# A typical ROS 2 tracked (differential) base with a Z1-like 6-joint arm and one camera.
# `namo-bt sim SCENE --ros2` serves the simulator through this file; `namo-bt run ... --ros2 FILE` drives it.
name: tracked-z1
domain_id: 0                  # ROS_DOMAIN_ID
namespace: ""                 # e.g. /robot1; relative topics below are resolved inside it
flavour: rmw_zenoh            # or ros2dds_bridge (zenoh-bridge-ros2dds keys: plain topic names)
zenoh_mode: client            # client of the robot's rmw_zenohd router; peer only for loopback tests
executive_node: namo_bt_executive
robot_node: namo_sim_robot    # the node name the simulator uses when it plays this robot
frames:
  world: odom                 # the frame the scene is expressed in (odometry must be in it)
  base: base_link
  tcp: pusher_pad             # pusher pad centre, looked up in TF (world -> ... -> tcp)
  camera: camera_optical      # OpenCV optical frame of the camera, looked up in TF
rates:
  control_hz: 50              # odometry / joint states / TF rate of the robot
  camera_hz: 2
limits:
  track_width: 0.5            # m: v = (l + r) / 2, omega = (r - l) / track_width
  max_track_speed: 0.6        # m/s
  odom_timeout: 0.5           # s without odometry: the running skill fails
  command_timeout: 0.5        # s without a twist: the robot stops (robot side)
base:
  cmd_vel: {topic: cmd_vel, type: geometry_msgs/msg/Twist}        # or geometry_msgs/msg/TwistStamped
odometry:
  odom: {topic: odom, type: nav_msgs/msg/Odometry}
  tf: {topic: /tf, static_topic: /tf_static}
arm:
  joints: [joint1, joint2, joint3, joint4, joint5, joint6]
  lower: [-2.6179938, 0.0, -2.8797932, -1.5184364, -1.3439035, -2.7925268]   # rad, inside the Z1's limits
  upper: [2.6179938, 2.9670597, 0.0, 1.5184364, 1.3439035, 2.7925268]
  joint_states: {topic: joint_states, type: sensor_msgs/msg/JointState}
  command: {topic: arm_controller/commands, type: std_msgs/msg/Float64MultiArray}
  # or: {topic: arm_controller/joint_trajectory, type: trajectory_msgs/msg/JointTrajectory, time_from_start: 0.1}
camera:
  image: {topic: camera/image_raw, type: sensor_msgs/msg/Image}   # or sensor_msgs/msg/CompressedImage
  info: {topic: camera/camera_info, type: sensor_msgs/msg/CameraInfo}
boxes:
  poses: {topic: boxes/poses, type: geometry_msgs/msg/PoseArray}  # header.frame_id = world frame
  # PoseArray has no ids: the ids in the order of the poses. Empty: no box poses from the robot.
  ids: auto                   # auto = the scene's box ids in scene order
estop:
  mode: topic                 # topic (std_msgs/Bool, true = engaged) or zero_twist
  topic: {topic: estop, type: std_msgs/msg/Bool}
