scenarios:
- trustcbf/merge-v0
controllers:
- tactical-optimistic
- tactical-pessimistic
- tactical-oracle
mixes:
  mixed:
    cooperative: 0.3333333333333333
    aggressive: 0.3333333333333333
    indifferent: 0.3333333333333333
  attack:
    cooperative: 0.1
    aggressive: 0.7
    indifferent: 0.2
seeds:
- 9600
- 9601
- 9602
- 9603
- 9604
- 9605
- 9606
- 9607
- 9608
- 9609
- 9610
- 9611
- 9612
- 9613
- 9614
- 9615
episodes: null
duration_s: 20.0
vehicles_count: 8
env_config: {}
record_steps: false
steps_format: csv.gz
