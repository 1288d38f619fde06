# True skin "paper_2019": the skin the simulator wraps around its segments unless told otherwise.
#
# It is skin_model.defaults.paper_skin() (2018 Table I sensor fits on the 2019 gauges, 2019 Eq 3
# surfaces fitted to 2018 Table II) made slightly non-ideal, as every real skin is (2019 §IV: "each
# sensor is unique", "each actuator is unique"). The deviations are fixed here, not random:
#   sensor slopes a0:   v1 +1.2 %, v2 -0.8 %, v3 +1.7 %, v4 -1.5 %, h1 +0.6 %, h2 -1.1 %,
#                       each pivoted about its installed length on the 17.5 mm x 100 mm segment
#                       (vertical 100 mm, horizontal 2 pi r - c - Delta_skin = 82.456 mm), so the
#                       nominal calibration still reads the installed lengths at rest;
#   actuator forces:    a1 +2.1 %, a2 -1.6 %, a3 +2.7 %, a4 -2.4 % (every b_j scaled).
# Estimators that use the nominal skin therefore carry <= 2 % strain and <= 3 % force errors, well
# inside the papers' reported accuracy. Units: IC, m, N, Pa (skin_model.config.parse_skin format).
name: paper_2019
tab_length: 0.0275          # m, c in 2019 Eq 4
sensor_standoff: 0.0        # m, vertical sensor line outside the segment surface
# Fabric dead band an elongating vertical sensor takes up before it stretches: the physical origin
# of the curvature offset (2018 Eq 5), which the estimator derives as slack / (l r) from the
# learned geometry (docs/design.md §5): 0.7 mm / (100 mm * 17.5 mm) = 0.4 1/m on the default segment.
# Not the paper's 1.5 1/m: a dead band that wide would hide most 2019 Table I bends (1.4-2.5 1/m),
# which the paper measured to 0.7 1/m (skin_model.defaults.SKIN_SLACK).
slack: 0.0007               # m
stretch:                    # Delta_skin spring, 2019 §V-A
  ratio: 0.5092958178940651
  reference_circumference: 0.10995574287564278
sensors:
  v1: {a0: 127765.0, a1: 10148.5, gauge_length: 0.08, linear_min: 0.088, linear_max: 0.128}
  v2: {a0: 120280.0, a1: 11997.0, gauge_length: 0.08, linear_min: 0.088, linear_max: 0.128}
  v3: {a0: 82631.25, a1: 14661.875, gauge_length: 0.08, linear_min: 0.088, linear_max: 0.128}
  v4: {a0: 123125.0, a1: 11087.5, gauge_length: 0.08, linear_min: 0.088, linear_max: 0.128}
  h1:
    a0: 154051.78619786684
    a1: 10224.239834161443
    gauge_length: 0.06595574287564278
    linear_min: 0.07255131716320706
    linear_max: 0.10552918860102845
  h2:
    a0: 149949.03504683808
    a1: 11037.518452842267
    gauge_length: 0.06595574287564278
    linear_min: 0.07255131716320706
    linear_max: 0.10552918860102845
actuators:
  a1:
    b0: 148.21822370035713
    b1: -0.0005309495842647003
    b2: -3027.6412685344385
    b3: 0.006368423567139252
    b4: 15047.932870370389
  a2:
    b0: 137.44064082188382
    b1: -0.0005139855563168722
    b2: -2788.7703749413836
    b3: 0.006321455241128828
    b4: 13566.444444444467
  a3:
    b0: 151.93135561169487
    b1: -0.0005522979575505628
    b2: -3091.9195907962458
    b3: 0.006582399265950423
    b4: 15366.962962962987
  a4:
    b0: 120.7926137026229
    b1: -0.0005134665841960642
    b2: -2495.1330118199785
    b3: 0.006239996888351752
    b4: 12527.592592592617
i2c:
  sensors: [0x10, 0x11, 0x12, 0x13, 0x14, 0x15]
  regulators: [0x20, 0x21, 0x22, 0x23]
# What only the simulator knows about this skin.
sim:
  # A compressed sensor buckles: it reads its installed length less this fraction of the
  # compression, not the kinematic length (2018 §II-A, §IV-C).
  buckle_ratio: 0.05
  noise_std: 3.0            # IC, Gaussian, per reading
  # Two spandex layers (140 x 160 mm), four McKibben actuators with their attachments and tubing
  # stubs, six sensors with boards, muslin and snaps: about 40 g, spread along the segment.
  mass: 0.040               # kg
