# ros2_control controllers for the paper's two-link arm (config/paper_two_link.yaml), on the robot.
# The controller node publishes std_msgs/Float64MultiArray on /effort_controller/commands,
# one torque per joint in the order of its `joints`: the topic of the effort
# forward_command_controller below.  It runs once per /joint_states message, so the
# joint_state_broadcaster's rate, the controller manager's update_rate, is the control rate:
# 1 / time_step of the sim section (0.001 s).  Steps: docs/new_arm.md, "On the robot".
controller_manager:
  ros__parameters:
    update_rate: 1000               # [Hz] = 1 / time_step
    joint_state_broadcaster:
      type: joint_state_broadcaster/JointStateBroadcaster
    effort_controller:
      type: forward_command_controller/ForwardCommandController

joint_state_broadcaster:
  ros__parameters:
    joints: [joint1, joint2]
    interfaces: [position, velocity, effort]

effort_controller:
  ros__parameters:
    joints: [joint1, joint2]
    interface_name: effort
