<!--
  15-DOF biped of the Chalmers posture-control paper (Wahde, Pettersson et al., 2002, Table 1):
  per leg ankle 2 (pitch, roll), knee 1, hip 3 (yaw, roll, pitch); spine 3 (yaw, roll, pitch).

  Frame: x forward, y left, z up; every joint rotates about +x (roll), +y (pitch) or +z (yaw),
  right-handed. Knee positive = flexion; hip pitch negative = thigh forward (flexion);
  spine pitch positive = trunk leaning forward.

  Numbers (masses, drive ratios, armature, torque limits) are derived and tabulated in
  docs/biped_model.md. In short: ~1.07 m tall, 21.4 kg; each joint is a Maxon RE35/RE25 motor,
  a 3.7:1 planetary gearbox and a Tr10x2 lead screw on a lever arm; armature is the rotor
  inertia reflected through that ratio (J N^2, and 2 J N^2 per axis of a differential pair);
  the actuator ctrlrange is the peak joint torque at the LMD18200's 6 A.

  Contact: only the four corner pads of each foot (spheres, r = 10 mm) touch the floor, so each
  corner's normal force is exactly what its touch sensor (a site enclosing the pad) reports.
  The other links touch the floor only (no self-collision), so a fallen robot lies on the ground.
-->
<mujoco model="chalmers_biped15">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <joint damping="0.5" limited="true"/>
    <!-- links: collide with the floor only (floor has contype 1; links have contype 0) -->
    <geom contype="0" conaffinity="1" friction="1.0 0.005 0.0001" rgba="0.6 0.6 0.65 1"/>
    <default class="pad">
      <geom type="sphere" size="0.01" density="0" rgba="0.9 0.2 0.2 1" condim="3"/>
    </default>
    <default class="corner">
      <site type="sphere" size="0.016" rgba="1 1 0 0.3"/>
    </default>
    <default class="link">
      <!-- small intermediate links of the 3-axis joints: no floor contact -->
      <geom type="sphere" size="0.03" contype="0" conaffinity="0" rgba="0.3 0.3 0.3 1"/>
    </default>
    <default class="foot">
      <!-- the sole plate carries mass and inertia but the pads carry the contact -->
      <geom type="box" contype="0" conaffinity="0" rgba="0.3 0.3 0.8 1"/>
    </default>
  </default>

  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1" contype="1" conaffinity="1" rgba="0.8 0.8 0.8 1"/>

    <!-- pelvis (group 007 "Hip"): free-floating base; body origin on the hip-joint line -->
    <body name="pelvis" pos="0 0 0.66">
      <freejoint name="root"/>
      <geom name="pelvis" type="box" size="0.06 0.11 0.05" pos="0 0 0.04" mass="3.0"/>

      <!-- spine joint (group 008): yaw, roll, pitch -->
      <body name="spine_yaw_link" pos="0 0 0.09">
        <joint name="spine_yaw" axis="0 0 1" range="-0.6 0.6" armature="0.0557"/>
        <geom class="link" mass="0.2"/>
        <body name="spine_roll_link">
          <joint name="spine_roll" axis="1 0 0" range="-0.3 0.3" armature="0.828"/>
          <geom class="link" mass="0.2"/>
          <body name="trunk">
            <joint name="spine_pitch" axis="0 1 0" range="-0.3 0.6" armature="0.828"/>
            <geom name="trunk" type="box" size="0.07 0.12 0.15" pos="0 0 0.17" mass="6.0"/>
          </body>
        </body>
      </body>

      <!-- left leg -->
      <body name="l_hip_yaw_link" pos="0 0.08 0">
        <joint name="l_hip_yaw" axis="0 0 1" range="-0.5 0.5" armature="0.0557"/>
        <geom class="link" mass="0.3"/>
        <body name="l_hip_roll_link">
          <joint name="l_hip_roll" axis="1 0 0" range="-0.5 0.5" armature="1.150"/>
          <geom class="link" mass="0.3"/>
          <body name="l_thigh">
            <joint name="l_hip_pitch" axis="0 1 0" range="-1.6 0.5" armature="1.656"/>
            <geom name="l_thigh" type="capsule" fromto="0 0 -0.03 0 0 -0.27" size="0.04" mass="2.5"/>
            <body name="l_shank" pos="0 0 -0.30">
              <joint name="l_knee" axis="0 1 0" range="0 2.2" armature="0.828"/>
              <geom name="l_shank" type="capsule" fromto="0 0 -0.03 0 0 -0.27" size="0.035" mass="1.8"/>
              <body name="l_ankle_link" pos="0 0 -0.30">
                <joint name="l_ankle_pitch" axis="0 1 0" range="-0.7 0.7" armature="1.656"/>
                <geom class="link" size="0.02" mass="0.1"/>
                <body name="l_foot">
                  <joint name="l_ankle_roll" axis="1 0 0" range="-0.4 0.4" armature="0.736"/>
                  <geom name="l_foot" class="foot" size="0.15 0.05 0.015" pos="0.04 0 -0.045" mass="1.0"/>
                  <geom name="l_pad_fl" class="pad" pos="0.18 0.04 -0.05"/>
                  <geom name="l_pad_fr" class="pad" pos="0.18 -0.04 -0.05"/>
                  <geom name="l_pad_rl" class="pad" pos="-0.10 0.04 -0.05"/>
                  <geom name="l_pad_rr" class="pad" pos="-0.10 -0.04 -0.05"/>
                  <site name="l_corner_fl" class="corner" pos="0.18 0.04 -0.05"/>
                  <site name="l_corner_fr" class="corner" pos="0.18 -0.04 -0.05"/>
                  <site name="l_corner_rl" class="corner" pos="-0.10 0.04 -0.05"/>
                  <site name="l_corner_rr" class="corner" pos="-0.10 -0.04 -0.05"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- right leg: mirror of the left (same axes, so the same sign conventions) -->
      <body name="r_hip_yaw_link" pos="0 -0.08 0">
        <joint name="r_hip_yaw" axis="0 0 1" range="-0.5 0.5" armature="0.0557"/>
        <geom class="link" mass="0.3"/>
        <body name="r_hip_roll_link">
          <joint name="r_hip_roll" axis="1 0 0" range="-0.5 0.5" armature="1.150"/>
          <geom class="link" mass="0.3"/>
          <body name="r_thigh">
            <joint name="r_hip_pitch" axis="0 1 0" range="-1.6 0.5" armature="1.656"/>
            <geom name="r_thigh" type="capsule" fromto="0 0 -0.03 0 0 -0.27" size="0.04" mass="2.5"/>
            <body name="r_shank" pos="0 0 -0.30">
              <joint name="r_knee" axis="0 1 0" range="0 2.2" armature="0.828"/>
              <geom name="r_shank" type="capsule" fromto="0 0 -0.03 0 0 -0.27" size="0.035" mass="1.8"/>
              <body name="r_ankle_link" pos="0 0 -0.30">
                <joint name="r_ankle_pitch" axis="0 1 0" range="-0.7 0.7" armature="1.656"/>
                <geom class="link" size="0.02" mass="0.1"/>
                <body name="r_foot">
                  <joint name="r_ankle_roll" axis="1 0 0" range="-0.4 0.4" armature="0.736"/>
                  <geom name="r_foot" class="foot" size="0.15 0.05 0.015" pos="0.04 0 -0.045" mass="1.0"/>
                  <geom name="r_pad_fl" class="pad" pos="0.18 0.04 -0.05"/>
                  <geom name="r_pad_fr" class="pad" pos="0.18 -0.04 -0.05"/>
                  <geom name="r_pad_rl" class="pad" pos="-0.10 0.04 -0.05"/>
                  <geom name="r_pad_rr" class="pad" pos="-0.10 -0.04 -0.05"/>
                  <site name="r_corner_fl" class="corner" pos="0.18 0.04 -0.05"/>
                  <site name="r_corner_fr" class="corner" pos="0.18 -0.04 -0.05"/>
                  <site name="r_corner_rl" class="corner" pos="-0.10 0.04 -0.05"/>
                  <site name="r_corner_rr" class="corner" pos="-0.10 -0.04 -0.05"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- torque motors, gear 1: ctrl is the joint torque in N m, clipped at the peak drive torque -->
  <actuator>
    <motor name="l_hip_yaw" joint="l_hip_yaw" ctrlrange="-11.4 11.4"/>
    <motor name="l_hip_roll" joint="l_hip_roll" ctrlrange="-47.5 47.5"/>
    <motor name="l_hip_pitch" joint="l_hip_pitch" ctrlrange="-57.0 57.0"/>
    <motor name="l_knee" joint="l_knee" ctrlrange="-28.5 28.5"/>
    <motor name="l_ankle_pitch" joint="l_ankle_pitch" ctrlrange="-57.0 57.0"/>
    <motor name="l_ankle_roll" joint="l_ankle_roll" ctrlrange="-38.0 38.0"/>
    <motor name="r_hip_yaw" joint="r_hip_yaw" ctrlrange="-11.4 11.4"/>
    <motor name="r_hip_roll" joint="r_hip_roll" ctrlrange="-47.5 47.5"/>
    <motor name="r_hip_pitch" joint="r_hip_pitch" ctrlrange="-57.0 57.0"/>
    <motor name="r_knee" joint="r_knee" ctrlrange="-28.5 28.5"/>
    <motor name="r_ankle_pitch" joint="r_ankle_pitch" ctrlrange="-57.0 57.0"/>
    <motor name="r_ankle_roll" joint="r_ankle_roll" ctrlrange="-38.0 38.0"/>
    <motor name="spine_yaw" joint="spine_yaw" ctrlrange="-11.4 11.4"/>
    <motor name="spine_roll" joint="spine_roll" ctrlrange="-28.5 28.5"/>
    <motor name="spine_pitch" joint="spine_pitch" ctrlrange="-28.5 28.5"/>
  </actuator>

  <!-- four corner force sensors per foot: normal force of the pad contact inside the site -->
  <sensor>
    <touch name="l_corner_fl" site="l_corner_fl"/>
    <touch name="l_corner_fr" site="l_corner_fr"/>
    <touch name="l_corner_rl" site="l_corner_rl"/>
    <touch name="l_corner_rr" site="l_corner_rr"/>
    <touch name="r_corner_fl" site="r_corner_fl"/>
    <touch name="r_corner_fr" site="r_corner_fr"/>
    <touch name="r_corner_rl" site="r_corner_rl"/>
    <touch name="r_corner_rr" site="r_corner_rr"/>
  </sensor>
</mujoco>
