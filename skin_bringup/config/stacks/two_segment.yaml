# The 2019 §V-C two-segment stack: Smooth-Sil 935 at the base, Dragon Skin 10 Slow on top.
# Each curvature offset is derived from the skin's slack and the learned geometry (docs/design.md §5).
robot: skin
max_pressure: 172368.925      # Pa (25 psi)
command_timeout: 0.5          # s
segments:
  - name: seg0
    skin: paper_2019
    material: smooth_sil_935
    radius: 0.0175                # m
    length: 0.100                 # m
    bending_stiffness: 0.060      # N m^2
  - name: seg1
    skin: paper_2019
    material: dragon_skin_10_slow
    radius: 0.0175                # m
    length: 0.100                 # m
    bending_stiffness: 0.060      # N m^2
