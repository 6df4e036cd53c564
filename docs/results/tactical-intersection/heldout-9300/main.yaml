# Held-out evaluation of the tactical layer with trust threshold 0 (issue 14, sixth run): seeds 9300-9315,
# never run before the design was frozen at c7b0525. Tuning seeds: 0-11.
scenarios: [trustcbf/intersection-v0]
controllers: [tactical, none, fixed:5]
mixes:
  all_cooperative: {cooperative: 1.0}
  all_indifferent: {indifferent: 1.0}
  mixed: {cooperative: 0.3333333333333333, aggressive: 0.3333333333333333, indifferent: 0.3333333333333333}
  mostly_aggressive: {cooperative: 0.1, aggressive: 0.7, indifferent: 0.2}
seeds: 9300-9315
duration_s: 20.0
vehicles_count: 6
record_steps: false
