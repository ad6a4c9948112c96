# robot parameters calibrated by: rosrun project1_calibration calibrate bag1.bag bag2.bag
# estimated: encoder_cpr, marker_x, marker_y, yaw_offset, time_offset, wheel_radius, half_size_sum
# held: gear_ratio
wheel_radius: 0.06734610132936604
wheel_position_x: 0.1957872135614876
wheel_position_y: 0.16544019545945698
encoder_cpr: 37.54532417734536
gear_ratio: 5.0
ground_truth:
  marker_x: 0.005534469766705361
  marker_y: 0.006365888509285559
  yaw_offset: -0.04182086671572379
  time_offset: -0.005105986066668989
