<launch>
  <!-- Odometry of the mecanum robot from /wheel_states (see README.md). The args that set
       a node parameter default to its definition's default (project1.core.parameters;
       tests/unit/test_parameters.py checks them). -->
  <arg name="initial_x" default="0.0"/>
  <arg name="initial_y" default="0.0"/>
  <arg name="initial_theta" default="0.0"/>
  <!-- Optional YAML with wheel_radius, wheel_position_x, wheel_position_y, encoder_cpr,
       gear_ratio (and ground_truth/...), e.g. the calibration's output. -->
  <arg name="params_file" default=""/>
  <arg name="velocity_source" default="ticks"/>
  <arg name="odometry_integration_type" default="0"/>
  <arg name="publish_tf" default="true"/>
  <arg name="align_to_ground_truth" default="false"/>
  <arg name="rviz" default="false"/>

  <param name="initial_x" value="$(arg initial_x)"/>
  <param name="initial_y" value="$(arg initial_y)"/>
  <param name="initial_theta" value="$(arg initial_theta)"/>

  <!-- clear_params: what an earlier launch (e.g. its params_file) set in the node's private
       namespace does not carry over into this one; initial_x/y/theta, outside it, are set
       above on every launch. -->
  <node pkg="project1" type="fw_omnidirectional_robot_node" name="fw_omnidirectional_robot_node"
        output="screen" required="true" clear_params="true">
    <rosparam if="$(eval params_file != '')" command="load" file="$(arg params_file)"/>
    <param name="velocity_source" value="$(arg velocity_source)"/>
    <param name="odometry_integration_type" value="$(arg odometry_integration_type)"/>
    <param name="publish_tf" value="$(arg publish_tf)"/>
    <param name="align_to_ground_truth" value="$(arg align_to_ground_truth)"/>
  </node>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz"
        args="-d $(find project1)/rviz/odometry.rviz"/>
</launch>
