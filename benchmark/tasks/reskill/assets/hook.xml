<!-- ReSkill hook scene (data collection, "FetchHook"): a long table, a block beyond reach and an L-shaped hook. -->
<mujoco model="reskill_hook">
  <compiler angle="radian" meshdir="@FETCH@/stls/fetch" texturedir="@FETCH@/textures"/>
  <option timestep="0.002"><flag warmstart="enable"/></option>
  <include file="@FETCH@/fetch/shared.xml"/>
  <include file="@HERE@/_materials.xml"/>
  <worldbody>
    <geom name="floor0" type="plane" pos="1.42 0.75 0" size="1.0 0.7 1" condim="3" material="floor_mat"/>
    <body name="floor0" pos="1.42 0.75 0">
      <site name="target0" type="sphere" pos="0 0 0.5" size="0.02" rgba="1 0 0 1"/>
    </body>
    <include file="@FETCH@/fetch/robot.xml"/>
    <body name="table0" pos="1.65 0.75 0.2">
      <geom type="box" size="0.5 0.45 0.2" mass="2000" material="table_mat"/>
    </body>
    <body name="object0" pos="0.025 0.025 0.025">
      <joint name="object0:joint" type="free" damping="0.01"/>
      <geom name="object0" type="box" size="0.025 0.025 0.025" condim="3" mass="2" material="block_mat"/>
      <site name="object0" type="sphere" pos="0 0 0" size="0.02" rgba="1 0 0 1"/>
    </body>
    <body name="hook" pos="1.0 0.025 0.025">
      <joint name="hook:joint" type="free" damping="0.01"/>
      <geom name="hook_base" type="box" size="0.4 0.015 0.015" condim="3" mass="2" material="block_mat"/>
      <geom name="hook_head" type="box" pos="0.4 0.085 0" size="0.015 0.1 0.015" condim="3" mass="2" material="block_mat"/>
      <site name="hook" type="sphere" pos="-0.25 0 0" size="0.002" rgba="1 0 0 1"/>
    </body>
    <light name="light0" directional="true" ambient="0.2 0.2 0.2" diffuse="0.8 0.8 0.8" specular="0.3 0.3 0.3" castshadow="false" pos="0 0 4" dir="0 0 -1"/>
  </worldbody>
</mujoco>
