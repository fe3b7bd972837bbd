<!--
  Vision-based reaching (paper Sec. 3.2.1): a 3-DoF arm with a gripper and a red cylinder target,
  seen from a camera vertically above the table.

  Frame: world z up, the table top is the plane z = 0, the arm base stands at the origin and
  faces +x. Units: metres, kilograms, radians.

  The arm is planar: three revolute joints with vertical axes (yaw), each limited to
  [-pi/2, pi/2]. The links move in the horizontal plane z = 0.10, above the target, so the
  arm never touches it; the two gripper fingers hang down to 1 cm above the target's top.
  Link lengths (joint to joint): 0.16, 0.14; joint 3 to the gripper centre: 0.10.
  Each joint is driven by a position servo (kp 40 N m/rad, kv 1.5 N m s/rad, torque limit
  10 N m); an env step runs 60 physics steps of 5 ms (0.3 s): a full 180 degree move of every
  joint ends within 0.01 degree of its target.
-->
<mujoco model="icac_reach">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast"/>

  <visual>
    <!-- no multisampling and no shadows: fast software rendering -->
    <quality offsamples="0" shadowsize="0"/>
    <global offwidth="640" offheight="640"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.4 0.4 0.4" specular="0 0 0"/>
  </visual>

  <default>
    <joint type="hinge" axis="0 0 1" range="-1.5707963 1.5707963" damping="0.05" armature="0.01"/>
    <position kp="40" kv="1.5" ctrlrange="-1.5707963 1.5707963" forcerange="-10 10"/>
    <!-- the arm collides with nothing: it moves above everything else in the scene -->
    <geom contype="0" conaffinity="0" density="500"/>
    <default class="link">
      <geom type="capsule" size="0.015" rgba="0.55 0.6 0.7 1"/>
    </default>
    <default class="finger">
      <geom type="box" size="0.008 0.004 0.025" rgba="0.15 0.15 0.15 1"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 2" dir="0 0 -1" diffuse="0.5 0.5 0.5" castshadow="false"/>
    <!-- table top, 1.2 m x 1.2 m (coarse grid spacing 0.2 m: few quads to draw) -->
    <geom name="table" type="plane" size="0.6 0.6 0.2" rgba="0.62 0.62 0.58 1"
          contype="1" conaffinity="1"/>
    <!-- camera vertically above the workspace centre; image right = +x, image up = +y -->
    <camera name="top" pos="0.03 0 1.05" fovy="45"/>
    <!-- a wider view of the same scene for humans -->
    <camera name="human" pos="0.75 -0.75 0.85" xyaxes="0.731 0.682 0 -0.435 0.466 0.770" fovy="45"/>

    <!-- base column: radius 4 cm, up to the arm plane -->
    <geom name="base" type="cylinder" pos="0 0 0.05" size="0.04 0.05" rgba="0.3 0.3 0.35 1"/>
    <body name="link1" pos="0 0 0.10">
      <joint name="joint1"/>
      <geom class="link" fromto="0 0 0 0.16 0 0"/>
      <body name="link2" pos="0.16 0 0">
        <joint name="joint2"/>
        <geom class="link" fromto="0 0 0 0.14 0 0" size="0.013"/>
        <body name="link3" pos="0.14 0 0">
          <joint name="joint3"/>
          <geom class="link" fromto="0 0 0 0.08 0 0" size="0.011"/>
          <!-- gripper: a palm bar across the link end and two fingers hanging down -->
          <geom name="palm" type="box" pos="0.085 0 0" size="0.006 0.03 0.008"
                rgba="0.15 0.15 0.15 1"/>
          <geom class="finger" pos="0.1 0.022 -0.025"/>
          <geom class="finger" pos="0.1 -0.022 -0.025"/>
          <!-- gripper centre: between the fingers, 0.10 m from joint 3 -->
          <site name="gripper_centre" pos="0.1 0 -0.025" size="0.005" rgba="1 1 0 0"/>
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
