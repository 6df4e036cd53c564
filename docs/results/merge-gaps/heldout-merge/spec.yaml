scenarios:
- trustcbf/merge-v0
controllers:
- tactical
mixes:
  coop:
    cooperative: 1.0
  indiff:
    indifferent: 1.0
  mixed:
    cooperative: 0.3333333333333333
    aggressive: 0.3333333333333333
    indifferent: 0.3333333333333333
  attack:
    cooperative: 0.1
    aggressive: 0.7
    indifferent: 0.2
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
