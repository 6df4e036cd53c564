scenarios:
- trustcbf/intersection-v0
controllers:
- tactical
mixes:
  all_cooperative:
    cooperative: 1.0
seeds:
- 9500
- 9501
- 9502
- 9503
- 9504
- 9505
- 9506
- 9507
episodes: null
duration_s: 20.0
vehicles_count: 6
env_config:
  controlled_vehicles: 4
record_steps: false
steps_format: csv.gz
