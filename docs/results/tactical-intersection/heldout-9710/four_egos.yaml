# Four tactical egos, one per corner, all-cooperative traffic; held-out seeds 9710-9717
# (8 seeds x 4 egos = 32 egos), never run before; design frozen at 2d0d58b (the 9500 design
# with the shared peer values read as of the previous frame). Tuning seeds: 0-7.
scenarios: [trustcbf/intersection-v0]
controllers: [tactical]
mixes:
  all_cooperative: {cooperative: 1.0}
seeds: 9710-9717
duration_s: 20.0
vehicles_count: 6
env_config: {controlled_vehicles: 4}
record_steps: false
