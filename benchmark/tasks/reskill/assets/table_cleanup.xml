<!-- ReSkill TableCleanup scene: one block and a tray (four sides tilted 0.84 rad, a base carrying a force sensor). -->
<mujoco model="reskill_table_cleanup">
  <compiler angle="radian" meshdir="@FETCH@/stls/fetch" texturedir="@FETCH@/textures"/>
  <option timestep="0.002"><flag warmstart="enable"/></option>
  <include file="@FETCH@/fetch/shared.xml"/>
  <include file="@HERE@/_materials.xml"/>
  <worldbody>
    <geom name="floor0" type="plane" pos="1.0 0.75 0" size="0.9 0.9 0.9" condim="3" material="floor_mat"/>
    <body name="floor0" pos="0.8 0.75 0">
      <site name="target0" type="box" pos="0 0 0.0001" size="0.038 0.038 0.001" rgba="0 1 0 0"/>
    </body>
    <include file="@FETCH@/fetch/robot.xml"/>
    <body name="table0" pos="1.35 0.75 0.2">
      <geom type="box" size="0.35 0.55 0.2" mass="2000" material="table_mat"/>
    </body>
    <body name="tray" pos="1.4 1.2 0.45">
      <!-- sides along x, at y = 0 and y = -0.28 relative to the tray frame -->
      <body name="tray_sides_x" pos="0 0 -0.02">
        <body name="tray_side1" euler="0.84 0 0">
          <geom type="box" size="0.16 0.04 0.008" mass="2000" material="tray_mat"/>
        </body>
        <body name="tray_side2" pos="0 -0.28 0" euler="-0.84 0 0">
          <geom type="box" size="0.16 0.04 0.008" mass="2000" material="tray_mat"/>
        </body>
      </body>
      <!-- sides along y, the same pair turned by 90 degrees about z -->
      <body name="tray_sides_y" pos="-0.14 -0.14 -0.02" euler="0 0 1.5708">
        <body name="tray_side3" euler="0.84 0 0">
          <geom type="box" size="0.16 0.04 0.008" mass="2000" material="tray_mat"/>
        </body>
        <body name="tray_side4" pos="0 -0.28 0" euler="-0.84 0 0">
          <geom type="box" size="0.16 0.04 0.008" mass="2000" material="tray_mat"/>
        </body>
      </body>
      <body name="tray_base_frame" pos="0 0 -0.04">
        <body name="tray_base" pos="0 -0.14 0">
          <geom name="tray_base" type="box" size="0.12 0.12 0.008" mass="2000" material="tray_base_mat"/>
          <site name="tray_sensor" type="box" size="0.12 0.12 0.008" rgba="0.8 1 0.5 0"/>
        </body>
      </body>
    </body>
    <body name="object0" pos="0.025 0.025 0.025">
      <joint name="object0:joint" type="free" damping="0.01"/>
      <geom name="object0" type="box" size="0.025 0.025 0.025" condim="3" mass="2" material="block0_mat"/>
      <site name="object0" type="sphere" pos="0 0 0" size="0.02" rgba="1 0 0 1"/>
    </body>
    <light name="light0" directional="true" ambient="0.2 0.2 0.2" diffuse="0.8 0.8 0.8" specular="0.3 0.3 0.3" castshadow="false" pos="0 0 4" dir="0 0 -1"/>
  </worldbody>
  <sensor>
    <force name="force_sensor" site="tray_sensor"/>
  </sensor>
</mujoco>
