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
- 6000
- 6001
- 6002
- 6003
- 6004
- 6005
- 6006
- 6007
- 6008
- 6009
- 6010
- 6011
- 6012
- 6013
- 6014
- 6015
episodes: null
duration_s: 20.0
vehicles_count: 6
env_config: {}
record_steps: false
steps_format: csv.gz
