<!--
  Fujitsu HOAP-2 humanoid for MuJoCo, written for this project from the figures restated in
  shared/hoap2/HOAP2_SPEC.md (Webots Hoap2.proto numbers: bodies, masses, centres of mass,
  inertias, joint anchors/axes/limits, collision boxes, sole touch plates). No Webots PROTO text or
  meshes are used; all geometry is boxes/cylinders/spheres of the spec's sizes.

  Conventions: x forward, y left, z up; every body frame is only translated w.r.t. its parent
  (spec §1), so all hinge axes are given in the root orientation at the zero pose (legs straight,
  arms pointing forward). Joint names are the Webots names; each joint has a position actuator of
  the same name. Lengths m, masses kg, inertias kg·m², angles rad.

  Style follows MuJoCo Menagerie (robotis_op3): compiler autolimits, default classes for
  joints/actuators/visual/collision/foot geoms, a "home" keyframe.
-->
<mujoco model="hoap2">
  <compiler angle="radian" autolimits="true"/>

  <!-- 5 ms step (Webots ran this robot's walk at 25 ms) with the implicit-in-velocity
       integrator: joint damping and actuator kv are integrated implicitly, which keeps the stiff
       position servos stable at this step size. The trial controller samples targets at 100 Hz,
       i.e. every 2 physics steps. Contact solref timeconst is 2 steps (10 ms). -->
  <option timestep="0.005" integrator="implicitfast"/>

  <default>
    <default class="hoap2">
      <!-- Servo/gear-train figures (our choice; the spec has none: Webots defaults are 0).
           armature 0.01 kg·m² ~ reflected rotor inertia of a small DC motor through a ~1:100
           harmonic drive; damping 1.0 N·m·s/rad (Menagerie op3: 1.084) models the gear train's
           viscous loss (integrated implicitly, free of cost); it keeps the sole-pressure signals
           clean (Eq. 2 regularity of the initial gait >= 1.1 vs 0.6-0.8 at damping 0.2). No frictionloss (Coulomb joint friction): the Webots model
           has none (staticFriction 0), and its 25 extra constraint rows made every step ~35 %
           slower (measured) and the solver iterate more under servo noise. -->
      <joint type="hinge" damping="1.0" armature="0.01"/>
      <!-- Position servo: kp 60 N·m/rad (a 0.15 rad error saturates the 9 N·m spec maxTorque),
           kv 0.8 N·m·s/rad for near-critical damping of a leg (I ~ 0.015 kg·m² incl. armature).
           forcerange = spec maxTorque ±9 N·m. ctrlrange inherits the joint range. The spec's
           maxVelocity 5 rad/s is enforced by the trial controller, which rate-limits targets. -->
      <position kp="60" kv="0.8" forcerange="-9 9" inheritrange="1"/>
      <site group="5" rgba="0.9 0.2 0.2 0.3"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0" material="body_grey"/>
        <default class="visual_dark">
          <geom material="body_dark"/>
        </default>
        <default class="visual_blue">
          <geom material="body_blue"/>
        </default>
      </default>
      <!-- Collision geoms touch the floor only (contype 0, conaffinity 1: no self-collision,
           our simplification for speed; the CPG keeps the limbs apart). Mass comes from the
           explicit <inertial> elements, so geoms carry no mass. -->
      <default class="collision">
        <geom type="box" group="3" contype="0" conaffinity="1" density="0" condim="3"
              friction="1.0 0.005 0.0001" solref="0.01 1" solimp="0.95 0.99 0.001"/>
        <!-- Feet and soles also collide with each other (contype 2 vs conaffinity 2), so the
             feet cannot pass through one another in a narrow stance. -->
        <default class="foot">
          <geom contype="2" conaffinity="3" rgba="0.3 0.3 0.3 1"/>
          <!-- Sole pads, the real contact surface (they protrude 6 mm below the foot box).
               Friction 1.0 = Webots' default Coulomb friction of the walk world; rolling and
               torsional terms are tiny. solref timeconst 10 ms (= 2 steps, MuJoCo's stability
               bound) with critical damping: a rubber-like sole that sinks ~0.5 mm under the body
               weight, no bounce.
               solimp 0.95..0.99 over 1 mm: stiff quickly, so the touch forces settle fast. -->
          <default class="sole">
            <geom group="3" rgba="0.1 0.1 0.1 1"/>
          </default>
        </default>
      </default>
    </default>
  </default>

  <asset>
    <material name="body_grey" rgba="0.78 0.78 0.80 1"/>
    <material name="body_dark" rgba="0.25 0.25 0.28 1"/>
    <material name="body_blue" rgba="0.20 0.35 0.70 1"/>
  </asset>

  <worldbody>
    <!-- Root = chest/upper torso incl. backpack (spec §3). Default spawn height in Webots 0.29;
         the home keyframe puts it at the crouched stance height instead. -->
    <body name="chest" pos="0 0 0.2955" childclass="hoap2">
      <freejoint name="root"/>
      <inertial pos="-0.03 0.000279815 0.0671529" mass="2.37622"
                fullinertia="0.008602 0.011272 0.009781 -0.000016 0.000478 -0.000003"/>
      <camera name="front" pos="0.9 0 0.0" xyaxes="0 1 0 0 0 1" mode="trackcom"/>
      <camera name="side" pos="0 -0.9 0.0" xyaxes="1 0 0 0 0 1" mode="trackcom"/>
      <site name="torso" pos="0 0 0" size="0.005"/>
      <!-- IMU: the Webots model has none, the real HOAP-2 has one in the chest; placed at the
           chest's centre of mass. -->
      <site name="imu" pos="-0.03 0 0.067" size="0.006"/>
      <geom class="collision" name="chest" size="0.05 0.067 0.0675" pos="-0.021 0 0.056"/>
      <geom class="collision" name="backpack" size="0.0315 0.067 0.0665" pos="-0.099 0 0.09"/>
      <geom class="collision" name="chest_low" size="0.0215 0.067 0.0265" pos="-0.089 0 -0.005"/>
      <geom class="visual" type="box" size="0.05 0.067 0.0675" pos="-0.021 0 0.056"/>
      <geom class="visual_blue" type="box" size="0.0315 0.067 0.0665" pos="-0.099 0 0.09"/>
      <geom class="visual_dark" type="box" size="0.0215 0.067 0.0265" pos="-0.089 0 -0.005"/>
      <geom class="visual_blue" type="box" size="0.002 0.03 0.02" pos="0.03 0 0.08"/>
      <geom class="visual_dark" type="cylinder" size="0.02 0.015" pos="-0.044 0 0.12"/>

      <!-- Pelvis ("waist") hangs off the chest through the waist pitch joint. -->
      <body name="pelvis" pos="0 0 0">
        <!-- Spec inertia has a principal moment of 6e-7 kg·m² (degenerate for a 0.5 kg, 0.13 m
             wide part); we use the solid-box inertia of its visual block 0.037×0.1335×0.0465
             about the spec CoM instead. -->
        <inertial pos="-0.025737 0.000362732 0.00556017" mass="0.49768"
                  diaginertia="0.00083 0.000146 0.000796"/>
        <joint name="body_joint_1" axis="0 -1 0" range="-0.017453 1.5708"/>
        <geom class="collision" name="pelvis" size="0.0185 0.06675 0.02325" pos="-0.034 0 0"/>
        <geom class="visual_dark" type="box" size="0.0185 0.06675 0.02325" pos="-0.034 0 0"/>
        <geom class="visual" type="box" size="0.0175 0.0125 0.04" pos="-0.034 0.039 -0.0235"/>
        <geom class="visual" type="box" size="0.0175 0.0125 0.04" pos="-0.034 -0.039 -0.0235"/>

        <!-- ===================== left leg: yaw -> pitch -> roll -> knee -> ankle pitch -> ankle roll -->
        <body name="l_hip_yaw" pos="-0.034 0.039 -0.055">
          <!-- Motor-housing bodies have only a mass in the spec (Webots derives a ~0 inertia from a
               1 mm box). We give them the inertia of a solid sphere of radius r about the joint
               centre, I = 2/5 m r²: r = 0.02 m here. -->
          <inertial pos="0 0 0" mass="0.039388" diaginertia="6.3e-06 6.3e-06 6.3e-06"/>
          <joint name="lleg_joint_1" axis="0 0 1" range="-0.541052 1.58825"/>
          <body name="l_hip_pitch" pos="0 0 0">
            <!-- 0.44 kg lumped hip motor block: sphere r = 0.025 m. -->
            <inertial pos="0 0 0" mass="0.438537" diaginertia="0.00011 0.00011 0.00011"/>
            <joint name="lleg_joint_3" axis="0 1 0" range="-1.43117 1.23918"/>
            <body name="l_thigh" pos="0 0 0">
              <inertial pos="0.0035 0.0006 -0.0033" mass="0.172696"
                        fullinertia="0.000532 0.000529 0.000112 0.000001 0.000069 -0.000005"/>
              <joint name="lleg_joint_2" axis="1 0 0" range="-0.36652 0.541052"/>
              <geom class="collision" name="l_thigh" size="0.026 0.0315 0.055" pos="0.013 0 -0.045"/>
              <geom class="visual" type="box" size="0.026 0.0315 0.055" pos="0.013 0 -0.045"/>
              <body name="l_shank" pos="0 0 -0.1">
                <!-- The spec's shank inertia equals the thigh's (copied in the source); it is a
                     plausible value for a 0.1 m segment of this mass, so we keep it. -->
                <inertial pos="0.0117225 0.00297242 -0.0429459" mass="0.285827"
                          fullinertia="0.000532 0.000529 0.000112 0.000001 0.000069 -0.000005"/>
                <joint name="lleg_joint_4" axis="0 1 0" range="-0.017453 2.26893"/>
                <geom class="collision" name="l_shank" size="0.0275 0.0315 0.05" pos="0.008 0 -0.05"/>
                <geom class="visual" type="box" size="0.0275 0.0315 0.05" pos="0.008 0 -0.05"/>
                <geom class="visual_dark" type="cylinder" size="0.022 0.03" pos="0.0082 0 0" zaxis="0 1 0"/>
                <body name="l_ankle" pos="0 0 -0.1">
                  <inertial pos="0.00465209 0.000781354 0.0032429" mass="0.171128"
                            diaginertia="0.000002 0.000006 0.000004"/>
                  <joint name="lleg_joint_5" axis="0 1 0" range="-1.06465 1.06465"/>
                  <body name="l_foot" pos="0 0 0">
                    <inertial pos="0.00382498 -0.000078506 -0.0248732" mass="0.136753"
                              fullinertia="0.000079 0.000139 0.000156 0 -0.000008 0"/>
                    <joint name="lleg_joint_6" axis="1 0 0" range="-0.43633 0.43633"/>
                    <geom class="foot" name="l_foot" size="0.0475 0.0325 0.0195" pos="0.01 0 -0.015"/>
                    <geom class="visual" type="box" size="0.0475 0.0325 0.0195" pos="0.01 0 -0.015"/>
                    <geom class="visual_dark" type="cylinder" size="0.008 0.033" pos="0.0032 0 0" zaxis="0 1 0"/>
                    <site name="l_foot" pos="0.0112 0 -0.0405" size="0.004"/>
                    <!-- Sole touch plate, rigidly on the foot (spec §4): 0.094 × 0.062 × 0.015,
                         centre (0.0112, 0, -0.033), 0.02 kg. Its contact surface is modelled by two
                         transverse capsules (r 4 mm) along the toe and heel edges: together they
                         span exactly the plate's 0.094 × 0.062 footprint and bottom (z -0.0075 in
                         the plate frame) and give the same support polygon as a flat box, with
                         8 instead of 16 contact points in double support (2× faster solver). Each
                         has its own pressure sensor (front, back), as the method's authors added a
                         second sensor per foot. Plate inertia (plate frame
                         rotated +90° about y) mapped to foot axes: Ixx=7e-6, Iyy=15e-6, Izz=21e-6. -->
                    <body name="l_sole" pos="0.0112 0 -0.033">
                      <inertial pos="0 0 0" mass="0.02" diaginertia="0.000007 0.000015 0.000021"/>
                      <geom class="sole" name="l_sole_front" type="capsule" size="0.004 0.027" pos="0.043 0 -0.0035" zaxis="0 1 0"/>
                      <geom class="sole" name="l_sole_back" type="capsule" size="0.004 0.027" pos="-0.043 0 -0.0035" zaxis="0 1 0"/>
                      <geom class="visual_dark" type="box" size="0.047 0.031 0.0075"/>
                      <!-- Touch-sensor volumes: front and back halves of the plate's bottom layer
                           (contact points lie there), split at x = 0 so no contact is counted twice. -->
                      <site name="l_sole_front" type="box" size="0.024 0.033 0.004" pos="0.024 0 -0.0075"/>
                      <site name="l_sole_back" type="box" size="0.024 0.033 0.004" pos="-0.024 0 -0.0075"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>

        <!-- ===================== right leg (mirror; spec CoMs used as given) -->
        <body name="r_hip_yaw" pos="-0.034 -0.039 -0.055">
          <inertial pos="0 0 0" mass="0.039388" diaginertia="6.3e-06 6.3e-06 6.3e-06"/>
          <joint name="rleg_joint_1" axis="0 0 1" range="-1.58825 0.541052"/>
          <body name="r_hip_pitch" pos="0 0 0">
            <inertial pos="0 0 0" mass="0.438575" diaginertia="0.00011 0.00011 0.00011"/>
            <joint name="rleg_joint_3" axis="0 1 0" range="-1.43117 1.23918"/>
            <body name="r_thigh" pos="0 0 0">
              <inertial pos="0.0034717 -0.000501018 -0.00328966" mass="0.172696"
                        fullinertia="0.000532 0.000529 0.000112 -0.000001 0.000069 0.000004"/>
              <joint name="rleg_joint_2" axis="1 0 0" range="-0.541052 0.36652"/>
              <geom class="collision" name="r_thigh" size="0.026 0.0315 0.055" pos="0.013 0 -0.045"/>
              <geom class="visual" type="box" size="0.026 0.0315 0.055" pos="0.013 0 -0.045"/>
              <body name="r_shank" pos="0 0 -0.1">
                <!-- Spec reuses the left shank numbers unmirrored (y CoM +0.003); kept as given. -->
                <inertial pos="0.0117225 0.00297242 -0.0429459" mass="0.285827"
                          fullinertia="0.000532 0.000529 0.000112 0.000001 0.000069 -0.000005"/>
                <joint name="rleg_joint_4" axis="0 1 0" range="-0.017453 2.26893"/>
                <geom class="collision" name="r_shank" size="0.0275 0.0315 0.05" pos="0.008 0 -0.05"/>
                <geom class="visual" type="box" size="0.0275 0.0315 0.05" pos="0.008 0 -0.05"/>
                <geom class="visual_dark" type="cylinder" size="0.022 0.03" pos="0.0082 0 0" zaxis="0 1 0"/>
                <body name="r_ankle" pos="0 0 -0.1">
                  <inertial pos="0.00465209 0.000781354 0.0032429" mass="0.171128"
                            diaginertia="0.000002 0.000006 0.000004"/>
                  <joint name="rleg_joint_5" axis="0 1 0" range="-1.06465 1.06465"/>
                  <body name="r_foot" pos="0 0 0">
                    <inertial pos="0.00382498 -0.000078506 -0.0248732" mass="0.136753"
                              fullinertia="0.000079 0.000139 0.000156 0 -0.000008 0"/>
                    <joint name="rleg_joint_6" axis="1 0 0" range="-0.43633 0.43633"/>
                    <geom class="foot" name="r_foot" size="0.0475 0.0325 0.0195" pos="0.01 0 -0.015"/>
                    <geom class="visual" type="box" size="0.0475 0.0325 0.0195" pos="0.01 0 -0.015"/>
                    <geom class="visual_dark" type="cylinder" size="0.008 0.033" pos="0.0032 0 0" zaxis="0 1 0"/>
                    <site name="r_foot" pos="0.0112 0 -0.0405" size="0.004"/>
                    <body name="r_sole" pos="0.0112 0 -0.033">
                      <inertial pos="0 0 0" mass="0.02" diaginertia="0.000007 0.000015 0.000021"/>
                      <geom class="sole" name="r_sole_front" type="capsule" size="0.004 0.027" pos="0.043 0 -0.0035" zaxis="0 1 0"/>
                      <geom class="sole" name="r_sole_back" type="capsule" size="0.004 0.027" pos="-0.043 0 -0.0035" zaxis="0 1 0"/>
                      <geom class="visual_dark" type="box" size="0.047 0.031 0.0075"/>
                      <site name="r_sole_front" type="box" size="0.024 0.033 0.004" pos="0.024 0 -0.0075"/>
                      <site name="r_sole_back" type="box" size="0.024 0.033 0.004" pos="-0.024 0 -0.0075"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- ===================== left arm (zero pose: pointing forward along +x) -->
      <body name="l_shoulder" pos="-0.034 0.0995 0.09">
        <inertial pos="0 0 0" mass="0.199031" diaginertia="3.2e-05 3.2e-05 3.2e-05"/>
        <!-- shoulder motor housing: sphere r = 0.02 m (mass only in the spec) -->
        <joint name="larm_joint_1" axis="0 1 0" range="-1.5882 2.6354"/>
        <body name="l_shoulder_roll" pos="0 0 0">
          <inertial pos="0.00991179 -0.00010261 -0.00228301" mass="0.201439"
                    fullinertia="0.000258 0.000278 0.000086 0 -0.00002 0"/>
          <joint name="larm_joint_2" axis="0 0 1" range="-0.0175 1.6755"/>
          <geom class="collision" name="l_shoulder" size="0.0265 0.022 0.048" pos="0.0045 0 -0.021"/>
          <geom class="visual_dark" type="box" size="0.0265 0.022 0.048" pos="0.0045 0 -0.021"/>
          <body name="l_upper_arm" pos="0 0 0">
            <inertial pos="0.0683622 -0.00294852 -0.0000262609" mass="0.218287"
                      fullinertia="0.000056 0.000105 0.000117 0.000002 0 0"/>
            <joint name="larm_joint_3" axis="1 0 0" range="-1.5882 1.5882"/>
            <geom class="collision" name="l_upper_arm" size="0.0335 0.021 0.0175" pos="0.066 0 0"/>
            <geom class="visual" type="box" size="0.0335 0.021 0.0175" pos="0.066 0 0"/>
            <body name="l_forearm" pos="0.101 0 0">
              <inertial pos="0.0462509 -0.00506704 -0.00529933" mass="0.167592"
                        fullinertia="0.000043 0.000105 0.000120 0.000004 0.000009 -0.000003"/>
              <joint name="larm_joint_4" axis="0 1 0" range="-2.0071 0.01745"/>
              <geom class="collision" name="l_elbow" size="0.01 0.0205 0.011" pos="0.008 0 0.003"/>
              <geom class="collision" name="l_forearm" size="0.03 0.021 0.015" pos="0.05 0 -0.003"/>
              <geom class="visual_dark" type="box" size="0.01 0.0205 0.011" pos="0.008 0 0.003"/>
              <geom class="visual" type="box" size="0.03 0.021 0.015" pos="0.05 0 -0.003"/>
              <body name="l_hand" pos="0.1 0 0">
                <inertial pos="0 0 0" mass="0.0472"
                          fullinertia="0.000006 0.000027 0.000031 -0.000007 0 0"/>
                <joint name="larm_joint_5" axis="1 0 0" range="-1.0472 1.0472"/>
                <geom class="collision" name="l_hand" size="0.0311 0.0025 0.01" pos="0.015 0.01 0"/>
                <geom class="visual_dark" type="box" size="0.0311 0.0025 0.01" pos="0.015 0.01 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- ===================== right arm -->
      <body name="r_shoulder" pos="-0.034 -0.0995 0.09">
        <inertial pos="0 0 0" mass="0.199031" diaginertia="3.2e-05 3.2e-05 3.2e-05"/>
        <joint name="rarm_joint_1" axis="0 1 0" range="-1.5882 2.6354"/>
        <body name="r_shoulder_roll" pos="0 0 0">
          <inertial pos="0.00991179 -0.000010018 -0.00228428" mass="0.201439"
                    fullinertia="0.000258 0.000278 0.000086 0 -0.00002 0"/>
          <joint name="rarm_joint_2" axis="0 0 1" range="-1.6755 0.0175"/>
          <geom class="collision" name="r_shoulder" size="0.0265 0.022 0.048" pos="0.0045 0 -0.021"/>
          <geom class="visual_dark" type="box" size="0.0265 0.022 0.048" pos="0.0045 0 -0.021"/>
          <body name="r_upper_arm" pos="0 0 0">
            <inertial pos="0.0686287 0.00296507 0.0000784781" mass="0.220645"
                      fullinertia="0.000057 0.000107 0.000118 -0.000002 0 0"/>
            <joint name="rarm_joint_3" axis="1 0 0" range="-1.5882 1.5882"/>
            <geom class="collision" name="r_upper_arm" size="0.0335 0.021 0.0175" pos="0.066 0 0"/>
            <geom class="visual" type="box" size="0.0335 0.021 0.0175" pos="0.066 0 0"/>
            <body name="r_forearm" pos="0.101 0 0">
              <inertial pos="0.0462381 0.00506243 -0.00529577" mass="0.167552"
                        fullinertia="0.000043 0.000105 0.000119 -0.000004 0.000009 0.000003"/>
              <joint name="rarm_joint_4" axis="0 1 0" range="-2.0071 0.01745"/>
              <geom class="collision" name="r_elbow" size="0.01 0.0205 0.011" pos="0.008 0 0.003"/>
              <geom class="collision" name="r_forearm" size="0.03 0.021 0.015" pos="0.05 0 -0.003"/>
              <geom class="visual_dark" type="box" size="0.01 0.0205 0.011" pos="0.008 0 0.003"/>
              <geom class="visual" type="box" size="0.03 0.021 0.015" pos="0.05 0 -0.003"/>
              <body name="r_hand" pos="0.1 0 0">
                <inertial pos="0 0 0" mass="0.0472"
                          fullinertia="0.000006 0.000027 0.000031 -0.000007 0 0"/>
                <joint name="rarm_joint_5" axis="1 0 0" range="-1.0472 1.0472"/>
                <geom class="collision" name="r_hand" size="0.0311 0.0025 0.01" pos="0.015 -0.01 0"/>
                <geom class="visual_dark" type="box" size="0.0311 0.0025 0.01" pos="0.015 -0.01 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- ===================== neck and head -->
      <body name="neck" pos="-0.034 0 0.09">
        <!-- neck housing: sphere r = 0.02 m (mass only in the spec) -->
        <inertial pos="0 0 0" mass="0.0208892" diaginertia="3.3e-06 3.3e-06 3.3e-06"/>
        <joint name="head_joint_1" axis="0 0 1" range="-1.0472 1.0472"/>
        <body name="head" pos="0.008 0 0.081">
          <inertial pos="0.000529511 -0.000235569 0.00394438" mass="0.0669886"
                    diaginertia="0.000047 0.000047 0.000039"/>
          <joint name="head_joint_2" axis="0 1 0" range="-0.2618 1.0472"/>
          <geom class="collision" name="head" type="sphere" size="0.038" pos="0 0 -0.007"/>
          <geom class="visual" type="sphere" size="0.038" pos="0 0 -0.007"/>
          <geom class="visual_dark" type="box" size="0.004 0.025 0.01" pos="0.034 0 0"/>
          <site name="head_top" pos="0 0 0.031" size="0.003"/>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- One position servo per joint, named like its joint, in the controller enum order
       (HOAP2_SPEC.md §5 = gait_sim_node.model.ALL_JOINTS). -->
  <actuator>
    <position class="hoap2" name="body_joint_1" joint="body_joint_1"/>
    <position class="hoap2" name="lleg_joint_1" joint="lleg_joint_1"/>
    <position class="hoap2" name="lleg_joint_3" joint="lleg_joint_3"/>
    <position class="hoap2" name="lleg_joint_2" joint="lleg_joint_2"/>
    <position class="hoap2" name="lleg_joint_4" joint="lleg_joint_4"/>
    <position class="hoap2" name="lleg_joint_5" joint="lleg_joint_5"/>
    <position class="hoap2" name="lleg_joint_6" joint="lleg_joint_6"/>
    <position class="hoap2" name="rleg_joint_1" joint="rleg_joint_1"/>
    <position class="hoap2" name="rleg_joint_3" joint="rleg_joint_3"/>
    <position class="hoap2" name="rleg_joint_2" joint="rleg_joint_2"/>
    <position class="hoap2" name="rleg_joint_4" joint="rleg_joint_4"/>
    <position class="hoap2" name="rleg_joint_5" joint="rleg_joint_5"/>
    <position class="hoap2" name="rleg_joint_6" joint="rleg_joint_6"/>
    <position class="hoap2" name="larm_joint_1" joint="larm_joint_1"/>
    <position class="hoap2" name="larm_joint_2" joint="larm_joint_2"/>
    <position class="hoap2" name="larm_joint_3" joint="larm_joint_3"/>
    <position class="hoap2" name="larm_joint_4" joint="larm_joint_4"/>
    <position class="hoap2" name="larm_joint_5" joint="larm_joint_5"/>
    <position class="hoap2" name="rarm_joint_1" joint="rarm_joint_1"/>
    <position class="hoap2" name="rarm_joint_2" joint="rarm_joint_2"/>
    <position class="hoap2" name="rarm_joint_3" joint="rarm_joint_3"/>
    <position class="hoap2" name="rarm_joint_4" joint="rarm_joint_4"/>
    <position class="hoap2" name="rarm_joint_5" joint="rarm_joint_5"/>
    <position class="hoap2" name="head_joint_2" joint="head_joint_2"/>
    <position class="hoap2" name="head_joint_1" joint="head_joint_1"/>
  </actuator>

  <sensor>
    <!-- Two pressure (touch) sensors per sole, front and back: sum of normal contact forces [N]
         inside each site volume. Order LF, LB, RF, RB. -->
    <touch name="l_sole_front" site="l_sole_front"/>
    <touch name="l_sole_back" site="l_sole_back"/>
    <touch name="r_sole_front" site="r_sole_front"/>
    <touch name="r_sole_back" site="r_sole_back"/>
    <!-- Torso IMU -->
    <accelerometer name="imu_acc" site="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <velocimeter name="imu_vel" site="imu"/>
    <framepos name="torso_pos" objtype="site" objname="torso"/>
  </sensor>

  <!-- Crouched standing pose = the initial (CPG) gait's zero-amplitude pose
       (gait_sim_node.gait.cpg_standing with the default CPGParams): hip pitch -0.5374, knee 1.1958,
       ankle pitch -0.6584 rad (ankle 1 cm behind the hip), arms down (shoulder pitch pi/2, roll ±10°, elbow -25°).
       Root height: 0.055 (root -> hip) + 0.165 (hip -> ankle) + 0.0405 (ankle -> sole) = 0.2605.
       qpos order = tree order: root(7), body_joint_1, lleg 1,3,2,4,5,6, rleg 1,3,2,4,5,6,
       larm 1..5, rarm 1..5, head_joint_1, head_joint_2. ctrl order = actuator order above. -->
  <keyframe>
    <key name="home"
         qpos="0 0 0.2605 1 0 0 0
               0
               0 -0.5374 0 1.1958 -0.6584 0
               0 -0.5374 0 1.1958 -0.6584 0
               1.5708 0.1745 0 -0.4363 0
               1.5708 -0.1745 0 -0.4363 0
               0 0"
         ctrl="0
               0 -0.5374 0 1.1958 -0.6584 0
               0 -0.5374 0 1.1958 -0.6584 0
               1.5708 0.1745 0 -0.4363 0
               1.5708 -0.1745 0 -0.4363 0
               0 0"/>
  </keyframe>
</mujoco>
