scenarios:
- trustcbf/merge-v0
- trustcbf/merge-main-v0
- trustcbf/intersection-v0
controllers:
- tactical
- trust
- trust-road
- fixed:0.5
- fixed:5
- none
- idm
mixes:
  mostly_cooperative:
    cooperative: 0.7
    aggressive: 0.1
    indifferent: 0.2
  mixed:
    cooperative: 0.3333333333333333
    aggressive: 0.3333333333333333
    indifferent: 0.3333333333333333
  mostly_aggressive:
    cooperative: 0.1
    aggressive: 0.7
    indifferent: 0.2
seeds:
- 0
- 1
- 2
- 3
- 4
- 5
- 6
- 7
- 8
- 9
episodes: 10
duration_s: 25.0
vehicles_count: 8
env_config: {}
record_steps: true
steps_format: csv.gz
