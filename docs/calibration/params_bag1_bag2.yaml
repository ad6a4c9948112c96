# robot parameters calibrated by: rosrun project1_calibration calibrate bag1.bag bag2.bag
# estimated: encoder_cpr, marker_x, marker_y, yaw_offset, time_offset, wheel_radius, l+w (wheel_position_x, wheel_position_y)
# held: gear_ratio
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
