# Four tactical egos, one per corner, all-cooperative traffic; held-out seeds 9500-9507
# (8 seeds x 4 egos = 32 egos), never run before; design frozen at 19a5d82 (the 9300 design
# plus the group liveness rule between egos). Tuning seeds: 0-7.
scenarios: [trustcbf/intersection-v0]
controllers: [tactical]
mixes:
  all_cooperative: {cooperative: 1.0}
seeds: 9500-9507
duration_s: 20.0
vehicles_count: 6
env_config: {controlled_vehicles: 4}
record_steps: false
