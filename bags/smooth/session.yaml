session: smooth
made_by: python tools/record_reference_bags.py --session smooth --seed 7
seed: 7
robot: smooth
segments:
- name: seg0
  material: smooth_sil_935
staircase:
  profile: staircase
  step: 1.0
  levels: 1
  dwell: 1.5
  axes:
  - x
  - y
  scale: 1.0
phases:
- kind: learning
  segment: seg0
  start: 6.06
  end: 17.05
  controller: ''
- kind: tracking
  segment: seg0
  start: 17.15
  end: 32.15
  controller: /smooth/seg0/ff_fb
metrics:
  tracking:
    seg0:
      controller: /smooth/seg0/ff_fb
      estimated:
        duration: 15.000000000000002
        samples: 1501
        error_per_second: 0.12962558641635843
        rms_error: 0.3276252626403893
        settling_time: 0.28125000000000044
        settling_time_median: 0.2700000000000006
        overshoot: 0.033127931432051616
        steady_error: 0.04741853525309292
        steps: 8
        settled: 8
      truth:
        duration: 15.000000000000002
        samples: 1501
        error_per_second: 0.14181506571491914
        rms_error: 0.31671976931258633
        settling_time: 0.34875000000000056
        settling_time_median: 0.3450000000000015
        overshoot: 0.0017800294397658512
        steady_error: 0.04018528746209308
        steps: 8
        settled: 8
  learned:
    seg0:
      bending_stiffness: 0.1049940059893127
      std: 0.0038326748290706814
      ci95: 0.0024351654077866517
      samples: 12
