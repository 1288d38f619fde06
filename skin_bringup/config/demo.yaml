# The demo experiment (`make demo`): the 2019 §V-C two-segment stack on the simulator, learning
# its geometry and stiffness (base first), then tracking a staircase with ff_fb on both segments.
# SI units throughout (REP 103): m, 1/m, Pa, N m^2, s.
format: 1
robot: skin
max_pressure: 172368.925      # Pa (25 psi): the driver never sends more
command_timeout: 0.5          # s
segments:
  - name: seg0                # the base: Smooth-Sil 935
    skin: paper_2019
    material: smooth_sil_935
    radius: 0.0175            # m, nominal; learned
    length: 0.100             # m, nominal; learned
    bending_stiffness: 0.060  # N m^2, the generalized 60 kN mm^2 until learned
  - name: seg1                # the top: Dragon Skin 10 Slow
    skin: paper_2019
    material: dragon_skin_10_slow
    radius: 0.0175
    length: 0.100
    bending_stiffness: 0.060
session:
  name: demo
  backend: sim                # sim, serial (set driver.port) or i2c (set driver.i2c_bus)
  seed: 7                     # the simulated plant's seed: the same run every time
  learn:
    geometry: true            # rest lengths, l and r (2019 Eq 4)
    stiffness: [seg0, seg1]   # K_b, base first (2019 §V-C)
  control:
    - name: ff_fb             # node /skin/<segment>/ff_fb
      mode: ff_fb             # learned feedforward + incremental PD (2019 Eqs 5-8)
  reference:                  # parameters of the reference node
    profile: staircase        # each axis to +1 1/m, back through 0 to -1 1/m (2019 Fig 5)
    step: 1.0                 # 1/m
    levels: 1
    dwell: 3.0                # s per level
    axes: [x, y]
    scales: [0.75]            # 2019 §V-C kept the stack's references within reach
  record: true                # MCAP bag of every /skin topic, /diagnostics and /clock
