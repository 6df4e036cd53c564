# Four tactical egos, one per corner, all-cooperative traffic; held-out seeds 9000-9003
# (4 seeds x 4 egos = 16 egos). Tuning seeds: 0-3.
scenarios: [trustcbf/intersection-v0]
controllers: [tactical]
mixes:
  all_cooperative: {cooperative: 1.0}
seeds: 9000-9003
duration_s: 20.0
vehicles_count: 6
env_config: {controlled_vehicles: 4}
record_steps: false
