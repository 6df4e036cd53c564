scenarios:
- trustcbf/intersection-v0
controllers:
- tactical
mixes:
  all_cooperative:
    cooperative: 1.0
seeds:
- 9710
- 9711
- 9712
- 9713
- 9714
- 9715
- 9716
- 9717
episodes: null
duration_s: 20.0
vehicles_count: 6
env_config:
  controlled_vehicles: 4
record_steps: false
steps_format: csv.gz
