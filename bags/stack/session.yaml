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
  start: 3.57
  end: 13.21
  controller: ''
- kind: learning
  segment: seg1
  start: 13.21
  end: 23.34
  controller: ''
- kind: tracking
  segment: seg0
  start: 23.48
  end: 38.48
  controller: /stack/seg0/ff_fb
- kind: tracking
  segment: seg1
  start: 23.48
  end: 38.48
  controller: /stack/seg1/ff_fb
metrics:
  tracking:
    seg0:
      controller: /stack/seg0/ff_fb
      estimated:
        duration: 15.000000000000002
        samples: 1501
        error_per_second: 0.07963948958963712
        rms_error: 0.22298814080136434
        settling_time: 0.20374999999999968
        settling_time_median: 0.20999999999999908
        overshoot: 0.05350369171460523
        steady_error: 0.044247321020452146
        steps: 8
        settled: 8
      truth:
        duration: 15.000000000000002
        samples: 1501
        error_per_second: 0.08388450975761261
        rms_error: 0.20931811957097818
        settling_time: 0.2674999999999998
        settling_time_median: 0.2450000000000001
        overshoot: 0.0014402120068745343
        steady_error: 0.035452660819979956
        steps: 8
        settled: 8
    seg1:
      controller: /stack/seg1/ff_fb
      estimated:
        duration: 15.000000000000002
        samples: 1501
        error_per_second: 0.0706048735497166
        rms_error: 0.2038669477824408
        settling_time: 0.17624999999999996
        settling_time_median: 0.17999999999999972
        overshoot: 0.057916492797506436
        steady_error: 0.05399902736973761
        steps: 8
        settled: 8
      truth:
        duration: 15.000000000000002
        samples: 1501
        error_per_second: 0.0849269405564091
        rms_error: 0.19183242903738476
        settling_time: 0.25749999999999973
        settling_time_median: 0.255
        overshoot: 0.002281631114056548
        steady_error: 0.048450396949804735
        steps: 8
        settled: 8
  learned:
    seg0:
      bending_stiffness: 0.11702226407003341
      std: 0.005529410151803407
      ci95: 0.003513219599274195
      samples: 12
    seg1:
      bending_stiffness: 0.06555063238093374
      std: 0.0025572339073550404
      ci95: 0.001624788908147482
      samples: 12
