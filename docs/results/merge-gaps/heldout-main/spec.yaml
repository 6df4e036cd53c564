scenarios:
- trustcbf/merge-main-v0
controllers:
- tactical
mixes:
  coop:
    cooperative: 1.0
  indiff:
    indifferent: 1.0
seeds:
- 5000
- 5001
- 5002
- 5003
- 5004
episodes: null
duration_s: 20.0
vehicles_count: 8
env_config: {}
record_steps: false
steps_format: csv.gz
