# 2019 §V-B on one Dragon Skin 10 Slow segment (the simulator): learn the geometry and the stiffness,
# then track the same staircase with the generalized feedforward (60 kN mm^2), the learned
# feedforward, PD feedback and both (2019 Fig 5 a-d, Table II). Part of paper.yaml (make paper).
# SI units throughout (REP 103): m, 1/m, Pa, N m^2, s.
format: 1
robot: skin
max_pressure: 172368.925      # Pa (25 psi)
command_timeout: 0.5          # s
segments:
  - name: seg0
    skin: paper_2019
    material: dragon_skin_10_slow
    radius: 0.0175            # m, nominal; learned
    length: 0.100             # m, nominal; learned
    bending_stiffness: 0.060  # N m^2, the generalized 60 kN mm^2 until learned
session:
  name: paper_dragon
  backend: sim
  seed: 7
  learn:
    geometry: true
    stiffness: [seg0]
  control:                    # each tracks the whole profile in turn, 2019 §V-B's order
    - name: ff_generalized
      mode: ff
      parameters:             # the controller node's parameters
        stiffness_source: fixed   # K_b = its bending_stiffness, default 60 kN mm^2
    - name: ff
      mode: ff                # the learned model
    - name: fb
      mode: fb                # incremental PD, kp 0.75 psi/(1/m), kd 0.005 (2019 Eq 8)
    - name: ff_fb
      mode: ff_fb
  reference:
    profile: staircase        # each axis to +1 1/m, back through 0 to -1 1/m (2019 Fig 5)
    step: 1.0
    levels: 1
    dwell: 3.0
    axes: [x, y]
  record: true
