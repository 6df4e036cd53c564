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
- 9300
- 9301
- 9302
- 9303
- 9304
- 9305
- 9306
- 9307
- 9308
- 9309
- 9310
- 9311
- 9312
- 9313
- 9314
- 9315
episodes: null
duration_s: 20.0
vehicles_count: 6
env_config: {}
record_steps: false
steps_format: csv.gz
