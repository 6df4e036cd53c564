# Four tactical egos, one per corner, all-cooperative traffic; held-out seeds 9100-9103
# (4 seeds x 4 egos = 16 egos), never run before the design was frozen at 51f8533. Tuning seeds: 0-3 (also 9000-9003, diagnosed).
scenarios: [trustcbf/intersection-v0]
controllers: [tactical]
mixes:
  all_cooperative: {cooperative: 1.0}
seeds: 9100-9103
duration_s: 20.0
vehicles_count: 6
env_config: {controlled_vehicles: 4}
record_steps: false
