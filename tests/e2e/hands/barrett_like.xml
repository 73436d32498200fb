<!-- A Barrett-like three-finger hand for tests/test_hand_import.py, made to
     the bh8-282 profile's dimensions: capsule fingers of radius 0.0125 m,
     proximal links 0.070 m between the joint axes, distal links whose tip
     sites lie 0.058 m from the distal axis and whose capsules reach 0.060 m
     (so the finger reaches 0.13 m, the profile's h, from its proximal
     axis), a palm cylinder of radius 0.045 m and depth 0.08 m, finger bases
     0.025 m off the palm's centre lines. The hand is mounted turned and
     moved in the world; its palm body's z axis points at the object.
     Finger 3's hinges turn the other way (negative ranges). -->
<mujoco model="barrett-like">
  <worldbody>
    <body name="mount" pos="0.1 -0.2 0.5" euler="30 -20 45">
      <body name="palm">
        <geom name="palm" type="cylinder" fromto="0 0 -0.08 0 0 0" size="0.045" mass="0.84"/>
        <geom name="badge" type="box" size="0.01 0.01 0.001" pos="0 0 -0.04" contype="0" conaffinity="0"
              group="1" mass="0"/>
        <site name="tcp" pos="0 0 0"/>
        <body name="F1_prox" pos="0.025 -0.025 0">
          <joint name="j11" axis="0 0 -1" range="0 90"/>
          <joint name="j12" axis="0 -1 0" range="0 220"/>
          <geom type="capsule" fromto="0 0 0 0.070 0 0" size="0.0125" mass="0.06"/>
          <body name="F1_dist" pos="0.070 0 0">
            <joint name="j13" axis="0 -1 0" range="0 100"/>
            <geom type="capsule" fromto="0 0 0 0.0475 0 0" size="0.0125" mass="0.06"/>
            <site name="F1_tip" pos="0.058 0 0"/>
          </body>
        </body>
        <body name="F2_prox" pos="0.025 0.025 0">
          <joint name="j21" axis="0 0 1" range="0 90"/>
          <joint name="j22" axis="0 -1 0" range="0 220"/>
          <geom type="capsule" fromto="0 0 0 0.070 0 0" size="0.0125" mass="0.06"/>
          <body name="F2_dist" pos="0.070 0 0">
            <joint name="j23" axis="0 -1 0" range="0 100"/>
            <geom type="capsule" fromto="0 0 0 0.0475 0 0" size="0.0125" mass="0.06"/>
            <site name="F2_tip" pos="0.058 0 0"/>
          </body>
        </body>
        <body name="F3_prox" pos="-0.025 0 0" euler="0 0 180">
          <joint name="j32" axis="0 1 0" range="-220 0"/>
          <geom type="capsule" fromto="0 0 0 0.070 0 0" size="0.0125" mass="0.06"/>
          <body name="F3_dist" pos="0.070 0 0">
            <joint name="j33" axis="0 1 0" range="-100 0"/>
            <geom type="capsule" fromto="0 0 0 0.0475 0 0" size="0.0125" mass="0.06"/>
            <site name="F3_tip" pos="0.058 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint joint1="j21" joint2="j11" polycoef="0 1 0 0 0"/>
    <joint joint1="j13" joint2="j12" polycoef="0 0.33 0 0 0"/>
    <joint joint1="j23" joint2="j22" polycoef="0 0.33 0 0 0"/>
    <joint joint1="j33" joint2="j32" polycoef="0 0.33 0 0 0"/>
  </equality>
  <actuator>
    <position joint="j11" kp="10" gear="2" forcerange="-1 1"/>
    <position joint="j12" kp="8" forcerange="-1.5 1.5"/>
    <position joint="j13" kp="5" forcerange="-0.8 0.8"/>
    <position joint="j22" kp="8" forcerange="-1.5 1.5"/>
    <position joint="j23" kp="5" forcerange="-0.8 0.8"/>
    <position joint="j32" kp="8" forcerange="-1.5 1.5"/>
    <position joint="j33" kp="5" forcerange="-0.8 0.8"/>
  </actuator>
</mujoco>
