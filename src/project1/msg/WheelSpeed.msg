# Wheel speeds from inverse kinematics of cmd_vel, motor side, in rad/min (the unit of the
# bags' /wheel_states velocity field). Labels are the physical wheels (rr = rear right).
Header header
float64 rpm_fl
float64 rpm_fr
float64 rpm_rr
float64 rpm_rl
