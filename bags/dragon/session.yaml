session: dragon
made_by: python tools/record_reference_bags.py --session dragon --seed 7
seed: 7
robot: dragon
segments:
- name: seg0
  material: dragon_skin_10_slow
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
  start: 4.96
  end: 15.57
  controller: ''
- kind: tracking
  segment: seg0
  start: 15.68
  end: 30.68
  controller: /dragon/seg0/ff_fb
metrics:
  tracking:
    seg0:
      controller: /dragon/seg0/ff_fb
      estimated:
        duration: 15.000000000000002
        samples: 1501
        error_per_second: 0.1050637050234478
        rms_error: 0.2908204862508123
        settling_time: 0.23374999999999954
        settling_time_median: 0.2199999999999992
        overshoot: 0.04034267794633739
        steady_error: 0.0515460978653165
        steps: 8
        settled: 8
      truth:
        duration: 15.000000000000002
        samples: 1501
        error_per_second: 0.12030043201302942
        rms_error: 0.28145001581952517
        settling_time: 0.2987499999999995
        settling_time_median: 0.2999999999999994
        overshoot: 0.002291449380775634
        steady_error: 0.04147790403856153
        steps: 8
        settled: 8
  learned:
    seg0:
      bending_stiffness: 0.06573005490044695
      std: 0.0025265547842278297
      ci95: 0.001605296323278568
      samples: 12
