<!--
  Parallel two-finger gripper pressing a compliant object (paper Fig. 10a), for MJX.

  Units SI (m, kg, N, s).  Both fingers slide along x and close symmetrically on
  the object; each fingertip pad carries a touch sensor.  The object is two
  light faces on slide joints, anchored at the object centre; sims applies each
  face's restoring force F = law(2 * delta_face) through qfrc_applied every step,
  so the object squeezed by delta = delta_l + delta_r pushes back with law(delta)
  on both pads (see sims/platforms.py).

  The model starts with the pads touching the faces at zero force (a warm start:
  no approach phase); first contact is still detected from the sensor reading.

  Numerics (probed, see sims/platforms.py): dt = 1 ms with the implicitfast
  integrator; contacts frictionless (condim 1), solref time constant 2 dt and a
  stiff impedance so the pad penetration stays at a few micrometres; no joint
  limits (the controller enforces the stroke, and sims adds a stiff stop for
  faces pushed past their rest position), so the constraint solver sees the two
  contacts only.
-->
<mujoco model="stiffjax_gripper">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 0" solver="Newton"
          iterations="4" ls_iterations="4" tolerance="1e-10">
    <flag frictionloss="disable" gravity="disable"/>
  </option>
  <default>
    <geom contype="0" conaffinity="0" condim="1"/>
  </default>
  <worldbody>
    <!-- fingers: joint coordinate = closing travel of that finger -->
    <body name="finger_l" pos="-0.025 0 0">
      <joint name="finger_l" type="slide" axis="1 0 0" damping="75"/>
      <inertial pos="0 0 0" mass="0.2" diaginertia="1e-5 1e-5 1e-5"/>
      <geom name="pad_l" type="sphere" size="0.005" rgba="0.2 0.4 0.8 1"/>
      <geom name="arm_l" type="capsule" fromto="-0.004 0 0 -0.004 0 0.05" size="0.003" rgba="0.5 0.5 0.5 1"/>
      <site name="touch_l" type="sphere" size="0.006"/>
    </body>
    <body name="finger_r" pos="0.025 0 0">
      <joint name="finger_r" type="slide" axis="-1 0 0" damping="75"/>
      <inertial pos="0 0 0" mass="0.2" diaginertia="1e-5 1e-5 1e-5"/>
      <geom name="pad_r" type="sphere" size="0.005" rgba="0.2 0.4 0.8 1"/>
      <geom name="arm_r" type="capsule" fromto="0.004 0 0 0.004 0 0.05" size="0.003" rgba="0.5 0.5 0.5 1"/>
      <site name="touch_r" type="sphere" size="0.006"/>
    </body>
    <!-- object: two faces, joint coordinate = compression of that face -->
    <body name="face_l" pos="-0.01 0 0">
      <joint name="face_l" type="slide" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="0.02" diaginertia="1e-6 1e-6 1e-6"/>
      <geom name="face_l" type="sphere" size="0.01" rgba="0.9 0.6 0.3 0.8"/>
    </body>
    <body name="face_r" pos="0.01 0 0">
      <joint name="face_r" type="slide" axis="-1 0 0"/>
      <inertial pos="0 0 0" mass="0.02" diaginertia="1e-6 1e-6 1e-6"/>
      <geom name="face_r" type="sphere" size="0.01" rgba="0.9 0.6 0.3 0.8"/>
    </body>
  </worldbody>
  <contact>
    <pair geom1="pad_l" geom2="face_l" condim="1" solref="0.002 1" solimp="0.99 0.999 0.001"/>
    <pair geom1="pad_r" geom2="face_r" condim="1" solref="0.002 1" solimp="0.99 0.999 0.001"/>
  </contact>
  <actuator>
    <motor name="grip_l" joint="finger_l" ctrlrange="-60 60"/>
    <motor name="grip_r" joint="finger_r" ctrlrange="-60 60"/>
  </actuator>
  <sensor>
    <touch name="touch_l" site="touch_l"/>
    <touch name="touch_r" site="touch_r"/>
  </sensor>
</mujoco>
