scenarios: [trustcbf/intersection-v0]
controllers: [tactical]
mixes:
  all_cooperative: {cooperative: 1.0}
  all_indifferent: {indifferent: 1.0}
  mixed: {cooperative: 0.3333333333333333, aggressive: 0.3333333333333333, indifferent: 0.3333333333333333}
  mostly_aggressive: {cooperative: 0.1, aggressive: 0.7, indifferent: 0.2}
seeds: [0,1,2,3,4,5,6,7,8,9,10,11]
duration_s: 20.0
vehicles_count: 6
record_steps: false
