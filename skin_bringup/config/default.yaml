# The packaged default experiment (what every executable uses when started with no `config`):
# one Dragon Skin 10 Slow segment, r = 17.5 mm, l = 100 mm, wrapped in the default (paper) skin.
# SI units throughout (REP 103): m, 1/m, Pa, N m^2, s.
robot: skin
max_pressure: 172368.925      # Pa (25 psi): the driver never sends more
command_timeout: 0.5          # s: a segment whose pressure/command stops this long is vented
segments:
  - name: seg0
    skin: paper_2019              # skin_model.defaults.paper_skin(): 2018 Table I/II fits
    material: dragon_skin_10_slow
    radius: 0.0175                # m, nominal; the estimator learns the real one (2019 Eq 4)
    length: 0.100                 # m, nominal; learned from the vertical rest lengths
    bending_stiffness: 0.060      # N m^2 (generalised 60 kN mm^2, 2019 §V-B) until learned
    # curvature_offset: absent, so the estimator derives it from the skin's slack (0.7 mm) and the
    # learned geometry, slack / (l r) = 0.4 1/m here (docs/design.md §5). Set it (1/m) to override, e.g.
    # 1.5 for the paper's hardware (2019 §V-A).
