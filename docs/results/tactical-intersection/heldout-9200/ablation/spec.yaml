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
- 9200
- 9201
- 9202
- 9203
- 9204
- 9205
- 9206
- 9207
- 9208
- 9209
- 9210
- 9211
- 9212
- 9213
- 9214
- 9215
episodes: null
duration_s: 20.0
vehicles_count: 6
env_config: {}
record_steps: false
steps_format: csv.gz
