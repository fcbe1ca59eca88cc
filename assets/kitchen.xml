<!-- when2ask-manip kitchen: a 6 x 6 m room with a table, a counter with a sink basin, an apple and
     three movable pieces of furniture. Geom groups: 2 = collidable and drawn in depth and RGB,
     3 = drawn in RGB only. Collision bits: floor 2, furniture 1, apple 3 (so the robot, whose
     geoms use bit 1, never touches the floor and the apple touches everything).
     Per-episode layout (table, counter, furniture, apple) is set at reset by moving these bodies;
     the dimensions below are read back by the Python code through named geoms and sites. -->
<mujoco model="when2ask_kitchen">
  <asset>
    <texture name="floor_tex" type="2d" builtin="checker" rgb1="0.72 0.66 0.58" rgb2="0.62 0.56 0.48"
             width="256" height="256"/>
    <material name="floor_mat" texture="floor_tex" texrepeat="6 6"/>
    <material name="wall_mat" rgba="0.88 0.87 0.84 1"/>
    <material name="wood_mat" rgba="0.55 0.38 0.22 1"/>
    <material name="counter_mat" rgba="0.80 0.80 0.78 1"/>
    <material name="cabinet_mat" rgba="0.35 0.42 0.52 1"/>
    <material name="steel_mat" rgba="0.62 0.65 0.68 1" specular="0.8" shininess="0.6"/>
    <material name="furniture_mat" rgba="0.30 0.55 0.40 1"/>
    <material name="apple_mat" rgba="0.80 0.08 0.08 1" specular="0.4"/>
  </asset>
  <worldbody>
    <light name="ceiling" pos="0 0 3.2" dir="0 0 -1" directional="false" diffuse="0.7 0.7 0.7"
           castshadow="false"/>
    <light name="fill" pos="-2 2 3" dir="0.5 -0.5 -1" diffuse="0.3 0.3 0.3" castshadow="false"/>
    <geom name="floor" type="plane" size="3 3 0.05" material="floor_mat" group="2"
          contype="2" conaffinity="2"/>
    <geom name="wall_east" type="box" pos="3.05 0 1.25" size="0.05 3.1 1.25" material="wall_mat" group="2"/>
    <geom name="wall_west" type="box" pos="-3.05 0 1.25" size="0.05 3.1 1.25" material="wall_mat" group="2"/>
    <geom name="wall_north" type="box" pos="0 3.05 1.25" size="3.1 0.05 1.25" material="wall_mat" group="2"/>
    <geom name="wall_south" type="box" pos="0 -3.05 1.25" size="3.1 0.05 1.25" material="wall_mat" group="2"/>

    <!-- Table: top 0.8 x 0.6 m at 0.75 m; the origin is the centre of its footprint on the floor. -->
    <body name="table" pos="1.8 0 0">
      <geom name="table_top" type="box" pos="0 0 0.73" size="0.4 0.3 0.02" material="wood_mat" group="2"/>
      <geom type="box" pos="0.36 0.26 0.355" size="0.025 0.025 0.355" material="wood_mat" group="2"/>
      <geom type="box" pos="-0.36 0.26 0.355" size="0.025 0.025 0.355" material="wood_mat" group="2"/>
      <geom type="box" pos="0.36 -0.26 0.355" size="0.025 0.025 0.355" material="wood_mat" group="2"/>
      <geom type="box" pos="-0.36 -0.26 0.355" size="0.025 0.025 0.355" material="wood_mat" group="2"/>
    </body>

    <!-- Counter (RoboCasa's 0.92 m high, 0.65 m deep), 2 m long, front facing +x, with a
         0.4 x 0.5 x 0.18 m sink basin in its middle. -->
    <body name="counter" pos="-2.675 0 0">
      <geom name="counter_cabinet" type="box" pos="0 0 0.36" size="0.325 1.0 0.36" material="cabinet_mat" group="2"/>
      <geom name="sink_floor" type="box" pos="0 0 0.73" size="0.2 0.25 0.01" material="steel_mat" group="2"/>
      <geom name="counter_back" type="box" pos="-0.2625 0 0.82" size="0.0625 1.0 0.1" material="counter_mat" group="2"/>
      <geom name="counter_front" type="box" pos="0.2625 0 0.82" size="0.0625 1.0 0.1" material="counter_mat" group="2"/>
      <geom name="counter_left" type="box" pos="0 0.625 0.82" size="0.2 0.375 0.1" material="counter_mat" group="2"/>
      <geom name="counter_right" type="box" pos="0 -0.625 0.82" size="0.2 0.375 0.1" material="counter_mat" group="2"/>
      <site name="sink_interior" type="box" pos="0 0 0.83" size="0.2 0.25 0.09" rgba="0.2 0.5 1 0.15" group="4"/>
    </body>

    <!-- Furniture that Navigate must avoid; bodies not used by an episode are parked off-stage. -->
    <body name="furniture0" pos="0 0 -5">
      <geom name="furniture0_geom" type="box" pos="0 0 0.45" size="0.25 0.25 0.45" material="furniture_mat" group="2"/>
    </body>
    <body name="furniture1" pos="0 0 -5">
      <geom name="furniture1_geom" type="cylinder" pos="0 0 0.3" size="0.22 0.3" material="furniture_mat" group="2"/>
    </body>
    <body name="furniture2" pos="0 0 -5">
      <geom name="furniture2_geom" type="box" pos="0 0 0.3" size="0.35 0.2 0.3" material="furniture_mat" group="2"/>
    </body>

    <body name="apple" pos="1.8 0 0.79">
      <freejoint name="apple_joint"/>
      <!-- explicit inertia: robosuite's compiler takes inertia from geom group 0 only -->
      <inertial pos="0 0 0" mass="0.15" diaginertia="6.5e-5 6.5e-5 6.5e-5"/>
      <geom name="apple_geom" type="sphere" size="0.033" material="apple_mat" group="2"
            contype="3" conaffinity="3" friction="1.5 0.02 0.001" condim="4"/>
      <geom name="apple_stem" type="capsule" fromto="0 0 0.028 0.004 0 0.045" size="0.004"
            rgba="0.35 0.22 0.1 1" group="3" contype="0" conaffinity="0"/>
    </body>

    <camera name="third_person" pos="0 -2.95 3.6" xyaxes="1 0 0 0 0.7 0.71" fovy="70"/>
    <camera name="overhead" pos="0 0 7.2" xyaxes="1 0 0 0 1 0" fovy="50"/>
  </worldbody>
</mujoco>
