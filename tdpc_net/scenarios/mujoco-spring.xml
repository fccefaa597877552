<!-- tdpc-net's mujoco-spring (docs/scenarios.md): the paper's slave arm and spring–damper as MuJoCo's own
     joint stiffness and damping, for the cross-check against the built-in exact map.  The arm's mass and
     the joint's stiffness and damping are set from the scenario when it loads (slave.mass_kg,
     environment.K, environment.B); the values here are the paper's. -->
<mujoco model="tdpc-net mujoco-spring">
  <option timestep="0.0005" integrator="Euler" gravity="0 0 0"/>
  <worldbody>
    <body name="arm">
      <joint name="slide" type="slide" axis="1 0 0" stiffness="5" damping="0.5" springref="0"/>
      <geom name="arm" type="box" size="0.01 0.01 0.01" mass="0.5" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>
