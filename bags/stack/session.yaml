session: stack
made_by: python tools/record_reference_bags.py --session stack --seed 7
seed: 7
robot: stack
segments:
- name: seg0
  material: smooth_sil_935
- name: seg1
  material: dragon_skin_10_slow
staircase:
  profile: staircase
  step: 1.0
  levels: 1
  dwell: 1.5
  axes:
  - x
  - y
  scale: 0.75
phases:
- kind: learning
  segment: seg0
  start: 7.42
  end: 17.69
  controller: ''
- kind: learning
  segment: seg1
  start: 17.69
  end: 28.56
  controller: ''
- kind: tracking
  segment: seg0
  start: 28.68
  end: 43.68
  controller: /stack/seg0/ff_fb
- kind: tracking
  segment: seg1
  start: 28.68
  end: 43.68
  controller: /stack/seg1/ff_fb
metrics:
  tracking:
    seg0:
      controller: /stack/seg0/ff_fb
      estimated:
        duration: 15.000000000000002
        samples: 1501
        error_per_second: 0.06708711454838542
        rms_error: 0.20039934312260582
        settling_time: 0.16999999999999973
        settling_time_median: 0.16000000000000025
        overshoot: 0.06545677132229644
        steady_error: 0.03952345186887607
        steps: 8
        settled: 8
      truth:
        duration: 15.000000000000002
        samples: 1501
        error_per_second: 0.07170875969095035
        rms_error: 0.1864718227673685
        settling_time: 0.23374999999999968
        settling_time_median: 0.22999999999999932
        overshoot: 0.001450128084965474
        steady_error: 0.03495559509083255
        steps: 8
        settled: 8
    seg1:
      controller: /stack/seg1/ff_fb
      estimated:
        duration: 15.000000000000002
        samples: 1501
        error_per_second: 0.06979034187365575
        rms_error: 0.20145100081561831
        settling_time: 0.16749999999999993
        settling_time_median: 0.15500000000000003
        overshoot: 0.06216344616433419
        steady_error: 0.054968232056822
        steps: 8
        settled: 8
      truth:
        duration: 15.000000000000002
        samples: 1501
        error_per_second: 0.0840649032498631
        rms_error: 0.18892516136777127
        settling_time: 0.24374999999999952
        settling_time_median: 0.23999999999999932
        overshoot: 0.002315306241904421
        steady_error: 0.04874073640478113
        steps: 8
        settled: 8
  learned:
    seg0:
      bending_stiffness: 0.1170504905202188
      std: 0.003584310610682235
      ci95: 0.0022773623120050657
      samples: 12
    seg1:
      bending_stiffness: 0.0652558813301966
      std: 0.0024958358399181854
      ci95: 0.0015857784372374218
      samples: 12
