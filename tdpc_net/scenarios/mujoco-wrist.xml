<!-- tdpc-net's mujoco-wrist (docs/scenarios.md): mujoco-contact's block, touched through a force sensor.  The arm
     (its mass set from the scenario, slave.mass_kg) carries a 50 g tip on a slide joint named "wrist" whose stiffness
     and damping are the sensor's compliance (2·10⁵ N/m, 140 N·s/m: ~320 Hz, damping ratio 0.7); f_s is the force
     that joint carries, as a strain-gauge sensor reads it.  The tip meets the block at x = 2 cm, as in mujoco-contact.
     The arm itself touches nothing. -->
<mujoco model="tdpc-net mujoco-wrist">
  <option timestep="0.0005" integrator="Euler" gravity="0 0 0"/>
  <worldbody>
    <body name="arm">
      <joint name="slide" type="slide" axis="1 0 0" damping="0"/>
      <geom name="arm" type="box" size="0.005 0.01 0.01" pos="-0.005 0 0" mass="0.5" condim="1" friction="0 0 0"
            contype="0" conaffinity="0"/>
      <body name="tip">
        <joint name="wrist" type="slide" axis="1 0 0" stiffness="200000" damping="140"/>
        <geom name="tip" type="box" size="0.005 0.01 0.01" pos="0.005 0 0" mass="0.05" condim="1" friction="0 0 0"/>
      </body>
    </body>
    <!-- the block's face at x = 0.03: the tip's (0.01 ahead of the arm's x) meets it at x_s = 2 cm -->
    <geom name="block" type="box" pos="0.08 0 0" size="0.05 0.05 0.05" condim="1" friction="0 0 0"
          solref="0.2 1" solimp="0.9 0.95 0.001"/>
  </worldbody>
</mujoco>
