scenarios:
- trustcbf/intersection-v0
controllers:
- tactical
mixes:
  all_cooperative:
    cooperative: 1.0
seeds:
- 9300
- 9301
- 9302
- 9303
episodes: null
duration_s: 20.0
vehicles_count: 6
env_config:
  controlled_vehicles: 4
record_steps: false
steps_format: csv.gz
