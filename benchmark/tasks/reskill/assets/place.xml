<!-- ReSkill block scene with one block (data collection, "FetchPlaceMultiGoal"): large table, one 5 cm block. -->
<mujoco model="reskill_place">
  <compiler angle="radian" meshdir="@FETCH@/stls/fetch" texturedir="@FETCH@/textures"/>
  <option timestep="0.002"><flag warmstart="enable"/></option>
  <include file="@FETCH@/fetch/shared.xml"/>
  <include file="@HERE@/_materials.xml"/>
  <worldbody>
    <geom name="floor0" type="plane" pos="1.0 0.75 0" size="0.9 0.7 1" condim="3" material="floor_mat"/>
    <body name="floor0" pos="0.8 0.75 0">
      <site name="target0" type="box" pos="0 0 0.0001" size="0.038 0.038 0.001" rgba="0 1 0 0.3"/>
    </body>
    <include file="@FETCH@/fetch/robot.xml"/>
    <body name="table0" pos="1.35 0.75 0.2">
      <geom type="box" size="0.35 0.55 0.2" mass="2000" material="table_mat"/>
    </body>
    <body name="object0" pos="0.025 0.025 0.025">
      <joint name="object0:joint" type="free" damping="0.01"/>
      <geom name="object0" type="box" size="0.025 0.025 0.025" condim="3" mass="2" material="block0_mat"/>
      <site name="object0" type="sphere" pos="0 0 0" size="0.02" rgba="1 0 0 1"/>
      <site name="block_sensor" type="box" pos="0 0 0" size="0.02 0.02 0.02" rgba="0.2 1 0.5 0.3"/>
    </body>
    <light name="light0" directional="true" ambient="0.2 0.2 0.2" diffuse="0.8 0.8 0.8" specular="0.3 0.3 0.3" castshadow="false" pos="0 0 4" dir="0 0 -1"/>
  </worldbody>
  <sensor>
    <force name="force_sensor" site="object0"/>
  </sensor>
</mujoco>
