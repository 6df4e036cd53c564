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
- 9000
- 9001
- 9002
- 9003
- 9004
- 9005
- 9006
- 9007
- 9008
- 9009
- 9010
- 9011
- 9012
- 9013
- 9014
- 9015
episodes: null
duration_s: 20.0
vehicles_count: 6
env_config: {}
record_steps: false
steps_format: csv.gz
