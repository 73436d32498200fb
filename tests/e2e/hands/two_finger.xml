<!-- A two-finger, parallel-jaw-like hand for tests/test_hand_import.py:
     box fingers 0.024 m thick in their flexion plane and 0.020 m wide
     along their hinges, proximal boxes 0.050 m long, distal boxes 0.040 m,
     standing straight out of a box palm (0.10 x 0.04 x 0.03 m) with a
     wrist flange (a cylinder of radius 0.03 m, 0.02 m deep) behind it. The
     palm's centre lies 0.01 m along the palm body's x; the fingers' hinges
     stand 0.04 m either side of it. No actuators: the joints' actuator
     force ranges give the torques; masses come from the geoms' volumes at
     MuJoCo's default density (1000 kg/m^3). two_finger.urdf is the same
     hand; two_finger.toml maps both. -->
<mujoco model="two-finger">
  <worldbody>
    <body name="palm">
      <geom type="box" size="0.05 0.02 0.015" pos="0.01 0 -0.015"/>
      <geom type="cylinder" size="0.03 0.01" pos="0.01 0 -0.04"/>
      <site name="tcp" pos="0.01 0 0.1"/>
      <body name="f1_prox" pos="0.05 0 0">
        <joint name="f1_j1" axis="0 1 0" range="-30 90" actuatorfrcrange="-2 2"/>
        <geom type="box" size="0.012 0.01 0.025" pos="0 0 0.025"/>
        <body name="f1_dist" pos="0 0 0.05">
          <joint name="f1_j2" axis="0 1 0" range="-90 0" actuatorfrcrange="-1 1"/>
          <geom type="box" size="0.012 0.01 0.02" pos="0 0 0.02"/>
          <site name="f1_end" pos="0 0 0.03"/>
        </body>
      </body>
      <body name="f2_prox" pos="-0.03 0 0">
        <joint name="f2_j1" axis="0 1 0" range="-90 30" actuatorfrcrange="-2 2"/>
        <geom type="box" size="0.012 0.01 0.025" pos="0 0 0.025"/>
        <body name="f2_dist" pos="0 0 0.05">
          <joint name="f2_j2" axis="0 1 0" range="0 90" actuatorfrcrange="-1 1"/>
          <geom type="box" size="0.012 0.01 0.02" pos="0 0 0.02"/>
          <site name="f2_end" pos="0 0 0.03"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
