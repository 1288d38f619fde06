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
  start: 0.0
  end: 11.79
  controller: ''
- kind: tracking
  segment: seg0
  start: 11.9
  end: 26.9
  controller: /dragon/seg0/ff_fb
metrics:
  tracking:
    seg0:
      controller: /dragon/seg0/ff_fb
      estimated:
        duration: 15.000000000000002
        samples: 1501
        error_per_second: 0.08960424722290261
        rms_error: 0.26493993691107365
        settling_time: 0.20500000000000027
        settling_time_median: 0.20000000000000018
        overshoot: 0.028982203689606023
        steady_error: 0.04877786493724334
        steps: 8
        settled: 8
      truth:
        duration: 15.000000000000002
        samples: 1501
        error_per_second: 0.10592873035801778
        rms_error: 0.2560347599994963
        settling_time: 0.26750000000000046
        settling_time_median: 0.2700000000000007
        overshoot: 0.0022834443288879402
        steady_error: 0.04138689426157576
        steps: 8
        settled: 8
  learned:
    seg0:
      bending_stiffness: 0.06586948946850858
      std: 0.0023074072978893547
      ci95: 0.0014660566534043953
      samples: 12
