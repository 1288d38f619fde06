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
  start: 0.0
  end: 13.34
  controller: ''
- kind: tracking
  segment: seg0
  start: 13.44
  end: 28.44
  controller: /smooth/seg0/ff_fb
metrics:
  tracking:
    seg0:
      controller: /smooth/seg0/ff_fb
      estimated:
        duration: 15.000000000000002
        samples: 1501
        error_per_second: 0.09465700541156462
        rms_error: 0.26857837301352355
        settling_time: 0.2112499999999999
        settling_time_median: 0.2050000000000004
        overshoot: 0.04395146935361072
        steady_error: 0.05184265014002121
        steps: 8
        settled: 8
      truth:
        duration: 15.000000000000002
        samples: 1501
        error_per_second: 0.10807921524961972
        rms_error: 0.2576879739165937
        settling_time: 0.28375000000000006
        settling_time_median: 0.2800000000000006
        overshoot: 0.0017492579498916694
        steady_error: 0.03984270082965568
        steps: 8
        settled: 8
  learned:
    seg0:
      bending_stiffness: 0.1052820248417889
      std: 0.004001218916803733
      ci95: 0.0025422532121110284
      samples: 12
