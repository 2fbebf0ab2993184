<!-- Materials the ReSkill scenes use beyond gymnasium-robotics' Fetch shared.xml. -->
<mujoco>
  <asset>
    <material name="block0_mat" specular="0" shininess="0.5" reflectance="0" rgba="0.9 0.1 0.1 1"/>
    <material name="block1_mat" specular="0" shininess="0.5" reflectance="0" rgba="0.1 0.2 0.9 1"/>
    <material name="tray_mat" specular="0" shininess="0.5" reflectance="0" rgba="0.5 0.34 0.1 1"/>
    <material name="tray_base_mat" specular="0" shininess="0.5" reflectance="0" rgba="0.28 0.18 0.04 1"/>
    <material name="clutter_mat" specular="0" shininess="0.5" reflectance="0" rgba="0.4 0.4 0.4 1"/>
  </asset>
  <actuator>
    <!-- Fetch finger position servos, as in the ReSkill scenes (ctrl = qpos + gripper action). -->
    <position name="robot0:l_gripper_finger_joint" joint="robot0:l_gripper_finger_joint" ctrllimited="true" ctrlrange="0 0.2" kp="30000" user="1"/>
    <position name="robot0:r_gripper_finger_joint" joint="robot0:r_gripper_finger_joint" ctrllimited="true" ctrlrange="0 0.2" kp="30000" user="1"/>
  </actuator>
</mujoco>
