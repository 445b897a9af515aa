<!-- HOAP-2 on a flat floor (Menagerie-style scene). Open with:
       python -m mujoco.viewer --mjcf=scene.xml -->
<mujoco model="hoap2 scene">
  <include file="hoap2.xml"/>

  <statistic center="0 0 0.2" extent="0.6"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="140" elevation="-20" offwidth="1280" offheight="960"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2"/>
  </asset>

  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1" directional="true"/>
    <!-- Floor: same contact parameters as the robot's geoms (see hoap2.xml "collision" class):
         Coulomb friction 1.0 (Webots walk world default), soft contact timeconst 10 ms, critically
         damped. contype 1 / conaffinity 3: collides with every robot collision geom. -->
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" contype="1" conaffinity="3"
          condim="3" friction="1.0 0.005 0.0001" solref="0.01 1" solimp="0.95 0.99 0.001"/>
  </worldbody>

  <!-- Fall sensors: 1 while a non-foot body (every body with a collision geom except feet and
       soles) touches the floor, else 0. Evaluated in C at every physics step, so the trial loop's
       fall test is one slice check (gait_sim_node.model.fall_sensor_slice). -->
  <sensor>
    <contact name="fall_chest" body1="chest" geom2="floor" data="found" num="1"/>
    <contact name="fall_pelvis" body1="pelvis" geom2="floor" data="found" num="1"/>
    <contact name="fall_l_thigh" body1="l_thigh" geom2="floor" data="found" num="1"/>
    <contact name="fall_l_shank" body1="l_shank" geom2="floor" data="found" num="1"/>
    <contact name="fall_r_thigh" body1="r_thigh" geom2="floor" data="found" num="1"/>
    <contact name="fall_r_shank" body1="r_shank" geom2="floor" data="found" num="1"/>
    <contact name="fall_l_shoulder_roll" body1="l_shoulder_roll" geom2="floor" data="found" num="1"/>
    <contact name="fall_l_upper_arm" body1="l_upper_arm" geom2="floor" data="found" num="1"/>
    <contact name="fall_l_forearm" body1="l_forearm" geom2="floor" data="found" num="1"/>
    <contact name="fall_l_hand" body1="l_hand" geom2="floor" data="found" num="1"/>
    <contact name="fall_r_shoulder_roll" body1="r_shoulder_roll" geom2="floor" data="found" num="1"/>
    <contact name="fall_r_upper_arm" body1="r_upper_arm" geom2="floor" data="found" num="1"/>
    <contact name="fall_r_forearm" body1="r_forearm" geom2="floor" data="found" num="1"/>
    <contact name="fall_r_hand" body1="r_hand" geom2="floor" data="found" num="1"/>
    <contact name="fall_head" body1="head" geom2="floor" data="found" num="1"/>
  </sensor>
</mujoco>
