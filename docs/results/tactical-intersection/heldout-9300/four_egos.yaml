# Four tactical egos, one per corner, all-cooperative traffic; held-out seeds 9300-9303
# (4 seeds x 4 egos = 16 egos), never run before the design was frozen at c7b0525. Tuning seeds: 0-3.
scenarios: [trustcbf/intersection-v0]
controllers: [tactical]
mixes:
  all_cooperative: {cooperative: 1.0}
seeds: 9300-9303
duration_s: 20.0
vehicles_count: 6
env_config: {controlled_vehicles: 4}
record_steps: false
