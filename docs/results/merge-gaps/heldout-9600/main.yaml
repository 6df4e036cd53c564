# merge-v0 gap choice from x = 225 m (MERGE_GAP_DEFAULTS), frozen at c6c8818; held-out seeds
# 9600-9615, never run before. Tuning seeds: 0-8.
scenarios: [trustcbf/merge-v0]
controllers: [tactical, fixed:5, trust-road, none]
mixes:
  all_cooperative: {cooperative: 1.0}
  all_indifferent: {indifferent: 1.0}
  mixed: {cooperative: 0.3333333333333333, aggressive: 0.3333333333333333, indifferent: 0.3333333333333333}
  attack: {cooperative: 0.1, aggressive: 0.7, indifferent: 0.2}
seeds: 9600-9615
duration_s: 20.0
vehicles_count: 8
record_steps: false
