<!--
  firebot hexapod: a 0.30 m x 0.16 m body and six 3-joint legs (coxa yaw, femur pitch, tibia pitch).
  Written by hand for firebot (generated once from a loop, then kept as plain MJCF).
  Units: SI (m, kg, s, rad, N, N*m). The geometry is mirrored in Python by
  firebot.sim.model.HexapodGeometry; tests/sim/test_sim_model.py checks that the two agree.
  Sign conventions (the same on both sides, so mirrored legs mirror each other):
    coxa  + : the foot swings forward (towards +x of the torso); 0 = neutral direction
    femur + : the femur lifts (knee up);                          0 = femur horizontal
    tibia + : the tibia folds down (knee flexes);                 0 = tibia in line with femur
  Collision filtering: robot geoms (default class "robot") have contype=2 conaffinity=1, so they
  collide with the floor and any geom with MuJoCo's default contype=1 (obstacles added through
  firebot.sim.model.model_xml), but never with each other.
  See docs/hexapod_model.md for the full table.
-->
<mujoco model="firebot_hexapod">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10" noslip_iterations="3"/>
  <size memory="4M"/>

  <visual>
    <global offwidth="1280" offheight="800"/>
    <quality shadowsize="2048"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.30 0.32 0.34" rgb2="0.22 0.24 0.26"
             width="512" height="512" mark="edge" markrgb="0.4 0.4 0.4"/>
    <material name="grid" texture="grid" texrepeat="8 8" texuniform="true" reflectance="0.05"/>
    <material name="body" rgba="0.80 0.25 0.15 1"/>
    <material name="link" rgba="0.25 0.25 0.28 1"/>
    <material name="foot" rgba="0.10 0.10 0.10 1"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.65 0.80" rgb2="0.15 0.15 0.20"
             width="256" height="256"/>
  </asset>

  <default>
    <!-- class "robot" (the torso's childclass) keeps these defaults off terrain geoms added by
         model_xml(), which get MuJoCo's contype=1 conaffinity=1 and so collide with the robot -->
    <default class="robot">
      <joint damping="0.3" armature="0.002" frictionloss="0.0"/>
      <geom contype="2" conaffinity="1" condim="3" friction="1.0 0.005 0.0001" material="link"/>
      <site group="3" rgba="0.2 0.8 0.2 0.5"/>
      <position kp="15" forcerange="-2.5 2.5"/>
      <default class="coxa">
        <joint range="-1.308996938995747 1.308996938995747"/>
        <geom type="capsule" size="0.014" mass="0.05"/>
        <position ctrlrange="-1.308996938995747 1.308996938995747"/>
      </default>
      <default class="femur">
        <joint range="-2.094395102393195 2.094395102393195"/>
        <geom type="capsule" size="0.011" mass="0.08"/>
        <position ctrlrange="-2.094395102393195 2.094395102393195"/>
      </default>
      <default class="tibia">
        <joint range="-2.617993877991494 2.617993877991494"/>
        <geom type="capsule" size="0.008" mass="0.05"/>
        <position ctrlrange="-2.617993877991494 2.617993877991494"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.012" mass="0.01" friction="1.1 0.005 0.0001" condim="3" material="foot"/>
        <site type="sphere" size="0.014"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- a shadowless directional light everywhere, plus a shadow-casting spot light that follows the
         robot (a directional light's shadow map spread over the infinite floor speckles the horizon) -->
    <light name="sun" pos="0 0 3" dir="0 0 -1" directional="true" diffuse="0.45 0.45 0.45" castshadow="false"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="1" friction="1.0 0.005 0.0001"/>
    <!-- FIREBOT_EXTRA_WORLDBODY (model_xml() inserts terrain and obstacles here) -->
    <body name="torso" pos="0 0 0.12" childclass="robot">
      <freejoint name="root"/>
      <light name="spot" mode="trackcom" pos="0.3 -0.3 1.5" dir="-0.2 0.2 -1" cutoff="35" diffuse="0.5 0.5 0.5" castshadow="true"/>
      <geom name="torso" type="box" size="0.15 0.08 0.025" mass="1.2" material="body"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <!-- camera housing: visual only (no mass, no collisions), shows which way is forward -->
      <geom name="camera_housing" type="box" pos="0.145 0.0125 0.015" size="0.01 0.03 0.012" mass="0" contype="0" conaffinity="0" material="foot"/>
      <!-- camera sites: frame = torso frame, so +x is straight ahead -->
      <site name="front_camera_site" pos="0.15 0 0.015" size="0.008"/>
      <site name="thermal_camera_site" pos="0.15 0.025 0.015" size="0.008"/>
      <!-- MuJoCo cameras look along their -z axis with +y up: xyaxes below make them look along +x -->
      <camera name="front_camera" pos="0.152 0 0.015" xyaxes="0 -1 0 0 0 1" fovy="70"/>
      <camera name="thermal_camera" pos="0.152 0.025 0.015" xyaxes="0 -1 0 0 0 1" fovy="50"/>
      <camera name="side_camera" mode="trackcom" pos="0.448 -0.672 0.364" xyaxes="0.832 0.555 0 -0.228 0.342 0.912" fovy="45"/>
      <body name="L1_coxa" pos="0.12 0.06 0" euler="0 0 0.785398163397448">
        <joint name="L1_coxa" class="coxa" axis="0 0 -1"/>
        <geom name="L1_coxa" class="coxa" fromto="0 0 0 0.045 0 0"/>
        <body name="L1_femur" pos="0.045 0 0">
          <joint name="L1_femur" class="femur" axis="0 -1 0"/>
          <geom name="L1_femur" class="femur" fromto="0 0 0 0.075 0 0"/>
          <body name="L1_tibia" pos="0.075 0 0">
            <joint name="L1_tibia" class="tibia" axis="0 1 0"/>
            <geom name="L1_tibia" class="tibia" fromto="0 0 0 0.12 0 0"/>
            <geom name="L1_foot" class="foot" pos="0.12 0 0"/>
            <site name="L1_foot" class="foot" pos="0.12 0 0"/>
          </body>
        </body>
      </body>
      <body name="L2_coxa" pos="0 0.08 0" euler="0 0 1.570796326794897">
        <joint name="L2_coxa" class="coxa" axis="0 0 -1"/>
        <geom name="L2_coxa" class="coxa" fromto="0 0 0 0.045 0 0"/>
        <body name="L2_femur" pos="0.045 0 0">
          <joint name="L2_femur" class="femur" axis="0 -1 0"/>
          <geom name="L2_femur" class="femur" fromto="0 0 0 0.075 0 0"/>
          <body name="L2_tibia" pos="0.075 0 0">
            <joint name="L2_tibia" class="tibia" axis="0 1 0"/>
            <geom name="L2_tibia" class="tibia" fromto="0 0 0 0.12 0 0"/>
            <geom name="L2_foot" class="foot" pos="0.12 0 0"/>
            <site name="L2_foot" class="foot" pos="0.12 0 0"/>
          </body>
        </body>
      </body>
      <body name="L3_coxa" pos="-0.12 0.06 0" euler="0 0 2.356194490192345">
        <joint name="L3_coxa" class="coxa" axis="0 0 -1"/>
        <geom name="L3_coxa" class="coxa" fromto="0 0 0 0.045 0 0"/>
        <body name="L3_femur" pos="0.045 0 0">
          <joint name="L3_femur" class="femur" axis="0 -1 0"/>
          <geom name="L3_femur" class="femur" fromto="0 0 0 0.075 0 0"/>
          <body name="L3_tibia" pos="0.075 0 0">
            <joint name="L3_tibia" class="tibia" axis="0 1 0"/>
            <geom name="L3_tibia" class="tibia" fromto="0 0 0 0.12 0 0"/>
            <geom name="L3_foot" class="foot" pos="0.12 0 0"/>
            <site name="L3_foot" class="foot" pos="0.12 0 0"/>
          </body>
        </body>
      </body>
      <body name="R1_coxa" pos="0.12 -0.06 0" euler="0 0 -0.785398163397448">
        <joint name="R1_coxa" class="coxa" axis="0 0 1"/>
        <geom name="R1_coxa" class="coxa" fromto="0 0 0 0.045 0 0"/>
        <body name="R1_femur" pos="0.045 0 0">
          <joint name="R1_femur" class="femur" axis="0 -1 0"/>
          <geom name="R1_femur" class="femur" fromto="0 0 0 0.075 0 0"/>
          <body name="R1_tibia" pos="0.075 0 0">
            <joint name="R1_tibia" class="tibia" axis="0 1 0"/>
            <geom name="R1_tibia" class="tibia" fromto="0 0 0 0.12 0 0"/>
            <geom name="R1_foot" class="foot" pos="0.12 0 0"/>
            <site name="R1_foot" class="foot" pos="0.12 0 0"/>
          </body>
        </body>
      </body>
      <body name="R2_coxa" pos="0 -0.08 0" euler="0 0 -1.570796326794897">
        <joint name="R2_coxa" class="coxa" axis="0 0 1"/>
        <geom name="R2_coxa" class="coxa" fromto="0 0 0 0.045 0 0"/>
        <body name="R2_femur" pos="0.045 0 0">
          <joint name="R2_femur" class="femur" axis="0 -1 0"/>
          <geom name="R2_femur" class="femur" fromto="0 0 0 0.075 0 0"/>
          <body name="R2_tibia" pos="0.075 0 0">
            <joint name="R2_tibia" class="tibia" axis="0 1 0"/>
            <geom name="R2_tibia" class="tibia" fromto="0 0 0 0.12 0 0"/>
            <geom name="R2_foot" class="foot" pos="0.12 0 0"/>
            <site name="R2_foot" class="foot" pos="0.12 0 0"/>
          </body>
        </body>
      </body>
      <body name="R3_coxa" pos="-0.12 -0.06 0" euler="0 0 -2.356194490192345">
        <joint name="R3_coxa" class="coxa" axis="0 0 1"/>
        <geom name="R3_coxa" class="coxa" fromto="0 0 0 0.045 0 0"/>
        <body name="R3_femur" pos="0.045 0 0">
          <joint name="R3_femur" class="femur" axis="0 -1 0"/>
          <geom name="R3_femur" class="femur" fromto="0 0 0 0.075 0 0"/>
          <body name="R3_tibia" pos="0.075 0 0">
            <joint name="R3_tibia" class="tibia" axis="0 1 0"/>
            <geom name="R3_tibia" class="tibia" fromto="0 0 0 0.12 0 0"/>
            <geom name="R3_foot" class="foot" pos="0.12 0 0"/>
            <site name="R3_foot" class="foot" pos="0.12 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- leg-major order: L1_coxa, L1_femur, L1_tibia, L2_coxa, ..., R3_tibia (18) -->
    <position name="L1_coxa" class="coxa" joint="L1_coxa"/>
    <position name="L1_femur" class="femur" joint="L1_femur"/>
    <position name="L1_tibia" class="tibia" joint="L1_tibia"/>
    <position name="L2_coxa" class="coxa" joint="L2_coxa"/>
    <position name="L2_femur" class="femur" joint="L2_femur"/>
    <position name="L2_tibia" class="tibia" joint="L2_tibia"/>
    <position name="L3_coxa" class="coxa" joint="L3_coxa"/>
    <position name="L3_femur" class="femur" joint="L3_femur"/>
    <position name="L3_tibia" class="tibia" joint="L3_tibia"/>
    <position name="R1_coxa" class="coxa" joint="R1_coxa"/>
    <position name="R1_femur" class="femur" joint="R1_femur"/>
    <position name="R1_tibia" class="tibia" joint="R1_tibia"/>
    <position name="R2_coxa" class="coxa" joint="R2_coxa"/>
    <position name="R2_femur" class="femur" joint="R2_femur"/>
    <position name="R2_tibia" class="tibia" joint="R2_tibia"/>
    <position name="R3_coxa" class="coxa" joint="R3_coxa"/>
    <position name="R3_femur" class="femur" joint="R3_femur"/>
    <position name="R3_tibia" class="tibia" joint="R3_tibia"/>
  </actuator>

  <sensor>
    <touch name="L1_foot_touch" site="L1_foot"/>
    <touch name="L2_foot_touch" site="L2_foot"/>
    <touch name="L3_foot_touch" site="L3_foot"/>
    <touch name="R1_foot_touch" site="R1_foot"/>
    <touch name="R2_foot_touch" site="R2_foot"/>
    <touch name="R3_foot_touch" site="R3_foot"/>
  </sensor>
</mujoco>
