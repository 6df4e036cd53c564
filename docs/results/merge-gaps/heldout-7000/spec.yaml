scenarios:
- trustcbf/merge-v0
- trustcbf/merge-main-v0
controllers:
- tactical
- fixed:8
- none
- fixed:5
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
- 7000
- 7001
- 7002
- 7003
- 7004
- 7005
- 7006
- 7007
- 7008
- 7009
- 7010
- 7011
- 7012
- 7013
- 7014
- 7015
episodes: null
duration_s: 20.0
vehicles_count: 8
env_config: {}
record_steps: false
steps_format: csv.gz
