scenarios:
- trustcbf/intersection-v0
controllers:
- tactical-optimistic
- tactical-pessimistic
- tactical-oracle
mixes:
  all_cooperative:
    cooperative: 1.0
  all_indifferent:
    indifferent: 1.0
  mixed:
    cooperative: 0.3333333333333333
    aggressive: 0.3333333333333333
    indifferent: 0.3333333333333333
  mostly_aggressive:
    cooperative: 0.1
    aggressive: 0.7
    indifferent: 0.2
seeds:
- 9100
- 9101
- 9102
- 9103
- 9104
- 9105
- 9106
- 9107
- 9108
- 9109
- 9110
- 9111
- 9112
- 9113
- 9114
- 9115
episodes: null
duration_s: 20.0
vehicles_count: 6
env_config: {}
record_steps: false
steps_format: csv.gz
