# True material "dragon_skin_10_slow": the 2019 Dragon Skin 10 Slow segment wrapped in its skin.
name: dragon_skin_10_slow
# K_b of skin and segment together, the 2019 §V-B learned value (65 +/- 4 kN mm^2). The bare
# elastomer (E = 265 kPa, I = pi r^4 / 4) is only 19.5 kN mm^2: the skin carries the rest.
bending_stiffness: 0.065    # N m^2
radius: 0.0175              # m (2019 §III)
length: 0.100               # m
# density and inner_radius: taken from skin_model.defaults.MATERIALS (1060 kg/m^3, solid).
# Kelvin-Voigt retardation time of skin and elastomer together (damping = damping_time * K_b):
# soft silicone, the spandex and the McKibben braids' friction make the bend overdamped. With the
# regulator's fill (0 -> 22 psi in 0.26 s) an open-loop 22 psi step settles within 5 % in 0.40 s,
# the paper's feedforward settling time (2019 Table II: 0.4 +/- 0.5 s).
damping_time: 0.10          # s
# Standard-linear-solid creep branch: a spring of creep_ratio * K_b in series with a dashpot of
# time constant creep_time, in parallel with K_b. The instantaneous stiffness is (1 + ratio) K_b,
# the long-term one K_b, so a held bend creeps by a few percent over seconds.
creep_ratio: 0.04
creep_time: 2.0             # s
