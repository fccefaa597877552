<!-- tdpc-net's mujoco-contact (docs/scenarios.md): the slave arm moves freely, then meets a compliant block
     whose surface is at x = 2 cm; the contact is MuJoCo's own, soft through solref/solimp.  The arm's mass is
     set from the scenario (slave.mass_kg). -->
<mujoco model="tdpc-net mujoco-contact">
  <option timestep="0.0005" integrator="Euler" gravity="0 0 0"/>
  <worldbody>
    <body name="arm">
      <joint name="slide" type="slide" axis="1 0 0" damping="0"/>
      <geom name="arm" type="box" size="0.01 0.01 0.01" mass="0.5" condim="1" friction="0 0 0"/>
    </body>
    <!-- a block whose face is at x = 0.02 + 0.01 (the arm's half width): contact begins at x_s = 2 cm -->
    <geom name="block" type="box" pos="0.08 0 0" size="0.05 0.05 0.05" condim="1" friction="0 0 0"
          solref="0.2 1" solimp="0.9 0.95 0.001"/>
  </worldbody>
</mujoco>
