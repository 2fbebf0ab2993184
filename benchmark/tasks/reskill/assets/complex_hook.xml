<!-- ComplexHook, primitive-shape port: the hook scene with a heavier table, up to nine flat boxes of clutter
     and one free object whose shape (box or cylinder), size, density and damping the env samples per episode.
     ReSkill's original scenes (residual-policy-learning's train_scene_hook_*.xml) use mesh objects; the geoms
     below are compiled at their largest size so that the compiled bounding volumes stay conservative when the
     env shrinks them at reset. -->
<mujoco model="reskill_complex_hook">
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
      <geom type="box" size="0.5 0.45 0.2" mass="20000" material="table_mat"/>
    </body>
    <body name="clutter0" pos="1.65 0.75 -1">
      <geom name="clutter0" type="box" size="0.05 0.05 0.005" mass="200" material="clutter_mat"/>
    </body>
    <body name="clutter1" pos="1.65 0.75 -1">
      <geom name="clutter1" type="box" size="0.05 0.05 0.005" mass="200" material="clutter_mat"/>
    </body>
    <body name="clutter2" pos="1.65 0.75 -1">
      <geom name="clutter2" type="box" size="0.05 0.05 0.005" mass="200" material="clutter_mat"/>
    </body>
    <body name="clutter3" pos="1.65 0.75 -1">
      <geom name="clutter3" type="box" size="0.05 0.05 0.005" mass="200" material="clutter_mat"/>
    </body>
    <body name="clutter4" pos="1.65 0.75 -1">
      <geom name="clutter4" type="box" size="0.05 0.05 0.005" mass="200" material="clutter_mat"/>
    </body>
    <body name="clutter5" pos="1.65 0.75 -1">
      <geom name="clutter5" type="box" size="0.05 0.05 0.005" mass="200" material="clutter_mat"/>
    </body>
    <body name="clutter6" pos="1.65 0.75 -1">
      <geom name="clutter6" type="box" size="0.05 0.05 0.005" mass="200" material="clutter_mat"/>
    </body>
    <body name="clutter7" pos="1.65 0.75 -1">
      <geom name="clutter7" type="box" size="0.05 0.05 0.005" mass="200" material="clutter_mat"/>
    </body>
    <body name="clutter8" pos="1.65 0.75 -1">
      <geom name="clutter8" type="box" size="0.05 0.05 0.005" mass="200" material="clutter_mat"/>
    </body>
    <body name="object0" pos="1.25 0.53 0.6">
      <joint name="object0:joint" type="free" damping="1.75"/>
      <inertial pos="0 0 0" mass="0.2" diaginertia="1e-4 1e-4 1e-4"/>
      <geom name="object0" type="box" size="0.035 0.035 0.035" contype="1" conaffinity="0" condim="3" material="block0_mat"/>
      <site name="object0" type="sphere" pos="0 0 0" size="0.002" rgba="1 0 0 0"/>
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
