# robot parameters calibrated by: rosrun project1_calibration calibrate bag1.bag bag2.bag
# estimated: encoder_cpr, marker_x, marker_y, yaw_offset, time_offset, wheel_radius, l+w (wheel_position_x, wheel_position_y)
# 1-sigma between recordings: encoder_cpr 0.0138, marker_x 0.0015, marker_y 0.00128, yaw_offset 0.00914, time_offset 0.00318, wheel_radius 0.00012, l+w (wheel_position_x, wheel_position_y) 0.00297
# held: gear_ratio
# odometry_noise: estimated from the ground truth; amcl: its omni-corrected alphas at update_min_d 0.2 m, update_min_a pi/6
wheel_radius: 0.06734610132939667
wheel_position_x: 0.19578721356185613
wheel_position_y: 0.1654401954597684
encoder_cpr: 37.54532417734536
gear_ratio: 5.0
ground_truth:
  marker_x: 0.005534469766409211
  marker_y: 0.006365888509617932
  yaw_offset: -0.041820866715210785
  time_offset: -0.0051059860665619815
odometry_noise:
  along_variance_per_metre: 0.00024051425350773612
  across_variance_per_metre: 2.485009161402425e-05
  heading_variance_per_metre: 0.0001877007337927426
  heading_variance_per_radian: 0.0004322405809140187
  position_variance_per_radian: 9.104163946055657e-08
amcl:
  odom_model_type: omni-corrected
  odom_alpha1: 1.7387672336805283e-07
  odom_alpha2: 0.0009385036689637129
  odom_alpha3: 0.0012025712675386806
  odom_alpha4: 0.0008255187006885412
  odom_alpha5: 0.00012425045807012123
