<!--
  CR16-class six-axis arm, written for settle from the public inertial figures of the Dobot
  CR16 URDF (Dobot-Arm ROS2 V4 description, cr16_robot.urdf):
  joint origins (parent->child xyz [m], URDF rpy [rad] = fixed-axis X, Y, Z = eulerseq "XYZ"),
  link masses [kg], centres of mass [m] and principal inertias [kg m^2] in the link frames.
  Every joint is a hinge about its local z axis.

  This file holds the rigid links only. The joint elasticity (harmonic-drive stiffness law),
  damping, mass scale and payload limits live in cr16.json beside it; settle::Robot applies
  them when it loads the model. The masses below are the URDF's; the mass scale of cr16.json
  multiplies them (the URDF links sum to 20.7 kg against the quoted 40 kg robot).

  Joint ranges are the motor limits (+-360 deg, J3 +-160 deg). settle checks them on every
  command; the simulation disables MuJoCo's limit constraints because the motors, not the
  links, are limited.

  The flange frame is the link6 frame (origin at the flange face, z out of the flange; the
  link's own centre of mass lies behind it at z = -0.0205 m). The payload (0 to 16 kg, its
  centre of mass and inertia given in this frame) is merged into link6 at load time.
-->
<mujoco model="cr16">
  <compiler angle="radian" eulerseq="XYZ"/>
  <option timestep="0.0005" integrator="RK4" gravity="0 0 -9.80665"/>
  <!-- Small buffers: the pipeline of an 8-body chain needs a few kB of stack, and there are no
       constraints or contacts (settle disables them). MuJoCo's defaults take 13 MB per mjData. -->
  <size nstack="20000" njmax="0" nconmax="0"/>
  <worldbody>
    <body name="link1" pos="0 0 0.1765">
      <joint name="joint1" type="hinge" axis="0 0 1" limited="true" range="-6.283185307179586 6.283185307179586"/>
      <inertial pos="-1.66e-6 -0.010819 0.0028389" mass="4.1649" diaginertia="0.020714 0.018824 0.014575"/>
      <body name="link2" pos="0 0 0" euler="1.5707963267948966 1.5707963267948966 0">
        <joint name="joint2" type="hinge" axis="0 0 1" limited="true" range="-6.283185307179586 6.283185307179586"/>
        <inertial pos="-0.20512 0 0.19538" mass="10.222" diaginertia="0.031498 0.06945 0.062387"/>
        <body name="link3" pos="-0.512 0 0">
          <joint name="joint3" type="hinge" axis="0 0 1" limited="true" range="-2.792526803190927 2.792526803190927"/>
          <inertial pos="-0.170201 0 0.061173" mass="3.75359" diaginertia="0.0060381 0.0119444 0.0107482"/>
          <body name="link4" pos="-0.363 0 0.191" euler="0 0 -1.5707963267948966">
            <joint name="joint4" type="hinge" axis="0 0 1" limited="true" range="-6.283185307179586 6.283185307179586"/>
            <inertial pos="0 0.0079873 -0.0058907" mass="1.16884" diaginertia="0.0029261 0.0015005 0.0027327"/>
            <body name="link5" pos="0 -0.125 0" euler="1.5707963267948966 0 0">
              <joint name="joint5" type="hinge" axis="0 0 1" limited="true" range="-6.283185307179586 6.283185307179586"/>
              <inertial pos="0 -0.0145468 -0.0045489" mass="1.22303" diaginertia="0.0033790 0.0014926 0.0032330"/>
              <body name="link6" pos="0 0.1084 0" euler="-1.5707963267948966 0 0">
                <joint name="joint6" type="hinge" axis="0 0 1" limited="true" range="-6.283185307179586 6.283185307179586"/>
                <inertial pos="0 0 -0.0205298" mass="0.20544" diaginertia="1.1012e-4 1.1066e-4 2.0518e-4"/>
                <site name="flange" pos="0 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <sensor>
    <accelerometer name="tcp_accelerometer" site="flange"/>
  </sensor>
</mujoco>
