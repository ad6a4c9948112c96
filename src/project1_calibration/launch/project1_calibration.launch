<launch>
  <!-- Running calibration of N, r and l+w from wheel_states and robot/pose (see README.md).
       Play a course bag alongside; the estimates are logged every print_period seconds and
       written to `output` at shutdown and on `rosservice call /calibration_node/save`. -->
  <!-- The args that set a node parameter default to its definition's default
       (project1_calibration.parameters; tests/unit/test_parameters.py checks them), but for
       output: the node's relative default lands in its working directory, which roslaunch
       makes ROS_HOME (~/.ros unless set); the arg names that place outright. -->
  <arg name="output" default="$(env HOME)/.ros/project1_calibration.yaml"/>
  <!-- Optional YAML in the params-file format: nominal values (used until estimated, and
       kept for what cannot be estimated) and ground_truth/... marker extrinsics. -->
  <arg name="params_file" default=""/>
  <arg name="slop" default="0.01"/>
  <arg name="print_period" default="2.0"/>

  <!-- clear_params: what an earlier launch (e.g. its params_file) set in the node's private
       namespace does not carry over into this one. -->
  <node pkg="project1_calibration" type="calibration_node" name="calibration_node"
        output="screen" required="true" clear_params="true">
    <rosparam if="$(eval params_file != '')" command="load" file="$(arg params_file)"/>
    <param name="output" value="$(arg output)"/>
    <param name="slop" value="$(arg slop)"/>
    <param name="print_period" value="$(arg print_period)"/>
  </node>
</launch>
