scenarios:
- trustcbf/merge-v0
- trustcbf/merge-main-v0
controllers:
- tactical
- tactical-optimistic
- tactical-pessimistic
- tactical-oracle
- fixed:5
mixes:
  mixed:
    cooperative: 0.3333333333333333
    aggressive: 0.3333333333333333
    indifferent: 0.3333333333333333
  attack:
    cooperative: 0.1
    aggressive: 0.7
    indifferent: 0.2
seeds: [9400, 9401, 9402, 9403, 9404, 9405, 9406, 9407]
duration_s: 20.0
vehicles_count: 8
record_steps: false
