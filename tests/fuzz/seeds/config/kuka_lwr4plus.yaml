# KUKA LWR4+, the robot of the paper.
# Link lengths from the vendor data sheet; limits from KUKA's specification.
# Acceleration and jerk limits are not published by KUKA for position
# control; when omitted they default to 5 x velocity (full speed in 0.2 s)
# and 20 x acceleration (full acceleration in 50 ms).
name: kuka_lwr4plus
base_frame: world
joint_names: [joint_a1, joint_a2, joint_a3, joint_a4, joint_a5, joint_a6, joint_a7]
links:
  d_bs_m: 0.3105   # base to shoulder (A2 axis)
  d_se_m: 0.400   # shoulder to elbow (A4 axis)
  d_ew_m: 0.390   # elbow to wrist (A6 axis)
  d_wf_m: 0.078   # wrist to flange
position_limit_deg: [170, 120, 170, 120, 170, 120, 170]
velocity_limit_deg_s: [110, 110, 128, 128, 204, 184, 184]
tool:
  length_m: 0.0
  rpy_deg: [0.0, 0.0, 0.0]
