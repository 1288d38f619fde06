# True material "smooth_sil_935": the 2019 Smooth-Sil 935 segment wrapped in its skin.
name: smooth_sil_935
# K_b of skin and segment, the 2019 §V-B learned value (105 +/- 7 kN mm^2); the bare elastomer
# (E = 536 kPa) is 39.5 kN mm^2.
bending_stiffness: 0.105    # N m^2
radius: 0.0175              # m (2019 §III)
length: 0.100               # m
# density and inner_radius: taken from skin_model.defaults.MATERIALS (1240 kg/m^3, solid).
damping_time: 0.10          # s, Kelvin-Voigt retardation time (2019 Table II: 0.4 s too)
creep_ratio: 0.03           # stiffer, less lossy elastomer than Dragon Skin 10 Slow
creep_time: 2.0             # s
