<!--
  Unitree Go2, written for ahc from the robot's published physical facts (Unitree's go2_description
  URDF and datasheet): link offsets, masses, centres of mass, inertia tensors, joint ranges.
  Collision primitives only (trunk box, head sphere, hip/thigh/calf capsules, foot spheres), no
  meshes: it compiles with no download. Actuators, sensors, sensor sites, the payload body and the
  solver options are added by ahc.envs.robots.build_robot from conf/robot and the sim group, in the same
  code path as for the Menagerie model.

  Frames follow the URDF: x forward, y left, z up; every leg joint at its link frame's origin.
  Inertia tensors are the URDF's (fullinertia = ixx iyy izz ixy ixz iyz, about the centre of mass);
  mirrored legs negate the y (left/right) or x (front/rear) terms of the centre of mass and the
  products of inertia that contain them.
-->
<mujoco model="go2_ahc">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="go2">
      <!-- Reflected rotor inertia (rotor inertia x gear ratio^2, order 1e-2 kg m^2) and a little
           viscous friction of the gearbox; the PD damping is in the actuators. -->
      <joint axis="0 1 0" armature="0.01" damping="0.1"/>
      <geom group="3" rgba="0.35 0.35 0.4 1"/>
      <default class="abduction">
        <joint axis="1 0 0" range="-1.0472 1.0472"/>
      </default>
      <default class="front_thigh">
        <joint range="-1.5708 3.4907"/>
      </default>
      <default class="rear_thigh">
        <joint range="-0.5236 4.5379"/>
      </default>
      <default class="knee">
        <joint range="-2.7227 -0.83776"/>
      </default>
      <default class="hip_shell">
        <geom type="capsule" size="0.046 0.02"/>
      </default>
      <default class="thigh_shell">
        <geom type="capsule" size="0.017" fromto="0 0 -0.02 0 0 -0.193"/>
      </default>
      <default class="shin_upper">
        <geom type="capsule" size="0.013" fromto="-0.004 0 -0.002 0.020 0 -0.119"/>
      </default>
      <default class="shin_lower">
        <geom type="capsule" size="0.011" fromto="0.020 0 -0.119 0.018 0 -0.180"/>
      </default>
      <!-- Foot: rubber sphere of radius 0.022 at the end of the 0.213 m calf. -->
      <default class="foot">
        <geom type="sphere" size="0.022" pos="-0.002 0 -0.213" rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 3" dir="0 0 -1" directional="true"/>
    <!-- No texture: every env holds a copy of the model, a checker texture would be 200 kB each. -->
    <geom name="floor" type="plane" size="0 0 0.05" rgba="0.3 0.35 0.4 1"/>

    <body name="trunk" pos="0 0 0.33" childclass="go2">
      <camera name="track" pos="0.9 -1.5 0.6" xyaxes="0.857 0.514 0 -0.17 0.284 0.944" mode="trackcom"/>
      <freejoint name="root"/>
      <inertial pos="0.021112 0 -0.005366" mass="6.921"
        fullinertia="0.02448 0.098077 0.107 0.00012166 0.0014849 -3.12e-05"/>
      <!-- URDF trunk collision box 0.3762 x 0.0935 x 0.114 m, and the head at the front. -->
      <geom name="trunk" type="box" size="0.1881 0.04675 0.057" rgba="0.25 0.25 0.3 1"/>
      <geom name="head" type="sphere" size="0.05" pos="0.285 0 0.0" rgba="0.25 0.25 0.3 1"/>

      <body name="FL_hip" pos="0.1934 0.0465 0">
        <inertial pos="-0.0054 0.00194 -0.000105" mass="0.678"
          fullinertia="0.00048 0.000884 0.000596 -3.01e-06 1.11e-06 -1.42e-06"/>
        <joint name="FL_hip" class="abduction"/>
        <geom name="FL_hip" class="hip_shell" pos="0 0.08 0" zaxis="0 1 0"/>
        <body name="FL_thigh" pos="0 0.0955 0">
          <inertial pos="-0.00374 -0.0223 -0.0327" mass="1.152"
            fullinertia="0.00584 0.0058 0.00103 8.72e-05 -0.000289 0.000808"/>
          <joint name="FL_thigh" class="front_thigh"/>
          <geom name="FL_thigh" class="thigh_shell"/>
          <body name="FL_calf" pos="0 0 -0.213">
            <inertial pos="0.0063 -0.0006 -0.1414" mass="0.241" fullinertia="0.00149 0.00146 5.3e-05 0 0 0"/>
            <joint name="FL_calf" class="knee"/>
            <geom name="FL_shin_upper" class="shin_upper"/>
            <geom name="FL_shin_lower" class="shin_lower"/>
            <geom name="FL_foot" class="foot"/>
          </body>
        </body>
      </body>

      <body name="FR_hip" pos="0.1934 -0.0465 0">
        <inertial pos="-0.0054 -0.00194 -0.000105" mass="0.678"
          fullinertia="0.00048 0.000884 0.000596 3.01e-06 1.11e-06 1.42e-06"/>
        <joint name="FR_hip" class="abduction"/>
        <geom name="FR_hip" class="hip_shell" pos="0 -0.08 0" zaxis="0 1 0"/>
        <body name="FR_thigh" pos="0 -0.0955 0">
          <inertial pos="-0.00374 0.0223 -0.0327" mass="1.152"
            fullinertia="0.00584 0.0058 0.00103 -8.72e-05 -0.000289 -0.000808"/>
          <joint name="FR_thigh" class="front_thigh"/>
          <geom name="FR_thigh" class="thigh_shell"/>
          <body name="FR_calf" pos="0 0 -0.213">
            <inertial pos="0.0063 0.0006 -0.1414" mass="0.241" fullinertia="0.00149 0.00146 5.3e-05 0 0 0"/>
            <joint name="FR_calf" class="knee"/>
            <geom name="FR_shin_upper" class="shin_upper"/>
            <geom name="FR_shin_lower" class="shin_lower"/>
            <geom name="FR_foot" class="foot"/>
          </body>
        </body>
      </body>

      <body name="RL_hip" pos="-0.1934 0.0465 0">
        <inertial pos="0.0054 0.00194 -0.000105" mass="0.678"
          fullinertia="0.00048 0.000884 0.000596 3.01e-06 -1.11e-06 -1.42e-06"/>
        <joint name="RL_hip" class="abduction"/>
        <geom name="RL_hip" class="hip_shell" pos="0 0.08 0" zaxis="0 1 0"/>
        <body name="RL_thigh" pos="0 0.0955 0">
          <inertial pos="-0.00374 -0.0223 -0.0327" mass="1.152"
            fullinertia="0.00584 0.0058 0.00103 8.72e-05 -0.000289 0.000808"/>
          <joint name="RL_thigh" class="rear_thigh"/>
          <geom name="RL_thigh" class="thigh_shell"/>
          <body name="RL_calf" pos="0 0 -0.213">
            <inertial pos="0.0063 -0.0006 -0.1414" mass="0.241" fullinertia="0.00149 0.00146 5.3e-05 0 0 0"/>
            <joint name="RL_calf" class="knee"/>
            <geom name="RL_shin_upper" class="shin_upper"/>
            <geom name="RL_shin_lower" class="shin_lower"/>
            <geom name="RL_foot" class="foot"/>
          </body>
        </body>
      </body>

      <body name="RR_hip" pos="-0.1934 -0.0465 0">
        <inertial pos="0.0054 -0.00194 -0.000105" mass="0.678"
          fullinertia="0.00048 0.000884 0.000596 -3.01e-06 -1.11e-06 1.42e-06"/>
        <joint name="RR_hip" class="abduction"/>
        <geom name="RR_hip" class="hip_shell" pos="0 -0.08 0" zaxis="0 1 0"/>
        <body name="RR_thigh" pos="0 -0.0955 0">
          <inertial pos="-0.00374 0.0223 -0.0327" mass="1.152"
            fullinertia="0.00584 0.0058 0.00103 -8.72e-05 -0.000289 -0.000808"/>
          <joint name="RR_thigh" class="rear_thigh"/>
          <geom name="RR_thigh" class="thigh_shell"/>
          <body name="RR_calf" pos="0 0 -0.213">
            <inertial pos="0.0063 0.0006 -0.1414" mass="0.241" fullinertia="0.00149 0.00146 5.3e-05 0 0 0"/>
            <joint name="RR_calf" class="knee"/>
            <geom name="RR_shin_upper" class="shin_upper"/>
            <geom name="RR_shin_lower" class="shin_lower"/>
            <geom name="RR_foot" class="foot"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
