<!--
  Vision-based reaching (paper Sec. 3.2.1): a 3-DoF arm with a gripper and a red cylinder target,
  seen from a camera vertically above the table.

  Frame: world z up, the table top is the plane z = 0, the arm base stands at the origin and
  faces +x. Units: metres, kilograms, radians.

  The arm is a yaw-pitch-pitch chain (docs/environments.md): joint 1 turns about the vertical
  axis on top of a 0.25 m base column, joint 2 (shoulder) and joint 3 (elbow) pitch. Each joint
  moves in [-pi/2, pi/2] about a zero pose: at q = 0 the upper arm is horizontal and the forearm
  hangs straight down, the gripper centre at the target centre's height, 0.22 m in front of the
  base. The shoulder spans straight down to straight up; the elbow bends from straight
  (q3 = -pi/2) to folded back (q3 = +pi/2), always one way, so a point of the workspace has one
  arm configuration (near the sides a second one, folded back from a downward upper arm, also
  hits the success disc of five of the held-out targets: docs/environments.md).
  Upper arm 0.22 m (shoulder to elbow), forearm 0.23 m (elbow to the gripper centre).
  Each joint is driven by a position servo (kp 200 N m/rad, kv 4 N m s/rad, torque limit
  10 N m); gravity is off (a real arm's controller compensates it). An env step runs 60 physics
  steps of 5 ms (0.3 s): any move of every joint ends within 0.001 degree of its target.
  The arm collides with nothing: it may pass through the target and the table.
-->
<mujoco model="icac_reach">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" gravity="0 0 0"/>

  <visual>
    <!-- no multisampling and no shadows: fast software rendering -->
    <quality offsamples="0" shadowsize="0"/>
    <global offwidth="640" offheight="640"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.4 0.4 0.4" specular="0 0 0"/>
  </visual>

  <default>
    <joint type="hinge" range="-1.5707963 1.5707963" damping="0.05" armature="0.01"/>
    <position kp="200" kv="4" ctrlrange="-1.5707963 1.5707963" forcerange="-10 10"/>
    <geom contype="0" conaffinity="0" density="500"/>
    <default class="link">
      <geom type="capsule" size="0.015" rgba="0.55 0.6 0.7 1"/>
    </default>
    <default class="finger">
      <geom type="box" size="0.025 0.004 0.008" rgba="0.15 0.15 0.15 1"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 2" dir="0 0 -1" diffuse="0.5 0.5 0.5" castshadow="false"/>
    <!-- table top, 1.2 m x 1.2 m (coarse grid spacing 0.2 m: few quads to draw) -->
    <geom name="table" type="plane" size="0.6 0.6 0.2" rgba="0.62 0.62 0.58 1"
          contype="1" conaffinity="1"/>
    <!-- camera vertically above the workspace; image right = +x, image up = +y -->
    <camera name="top" pos="0.05 0 1.10" fovy="45"/>
    <!-- a wider view of the same scene for humans -->
    <camera name="human" pos="0.75 -0.75 0.85" xyaxes="0.731 0.682 0 -0.435 0.466 0.770" fovy="45"/>

    <!-- base column: radius 4 cm, up to the shoulder -->
    <geom name="base" type="cylinder" pos="0 0 0.125" size="0.04 0.125" rgba="0.3 0.3 0.35 1"/>
    <body name="link1" pos="0 0 0.25">
      <joint name="joint1" axis="0 0 1"/>
      <geom type="sphere" size="0.025" rgba="0.3 0.3 0.35 1"/>
      <!-- upper arm: horizontal at q2 = 0, positive q2 lifts it -->
      <body name="link2">
        <joint name="joint2" axis="0 -1 0"/>
        <geom class="link" fromto="0 0 0 0.22 0 0"/>
        <!-- forearm: bent 90 degrees down from the upper arm at q3 = 0, positive q3 folds it back -->
        <body name="link3" pos="0.22 0 0" axisangle="0 1 0 1.5707963">
          <joint name="joint3" axis="0 1 0"/>
          <geom class="link" fromto="0 0 0 0.19 0 0" size="0.012"/>
          <!-- gripper: a palm bar across the forearm's end and two fingers along it -->
          <geom name="palm" type="box" pos="0.195 0 0" size="0.006 0.03 0.008"
                rgba="0.15 0.15 0.15 1"/>
          <geom class="finger" pos="0.22 0.022 0"/>
          <geom class="finger" pos="0.22 -0.022 0"/>
          <!-- gripper centre: between the fingers, 0.23 m from the elbow -->
          <site name="gripper_centre" pos="0.23 0 0" size="0.005" rgba="1 1 0 0"/>
        </body>
      </body>
    </body>

    <!-- red cylinder target (radius 5 cm, height 4 cm) standing on the table; placed by the env.
         The paper gives no size; at 2 cm (2x2 pixels at 48x48) the CAE never encoded it
         (docs/results.md) -->
    <body name="target" mocap="true" pos="0.3 0 0.02">
      <geom name="target" type="cylinder" size="0.05 0.02" rgba="0.9 0.05 0.05 1"/>
    </body>
  </worldbody>

  <actuator>
    <position name="joint1" joint="joint1"/>
    <position name="joint2" joint="joint2"/>
    <position name="joint3" joint="joint3"/>
  </actuator>
</mujoco>
