scenarios: [trustcbf/intersection-v0]
controllers: [tactical, none]
mixes:
  all_cooperative: {cooperative: 1.0}
  all_indifferent: {indifferent: 1.0}
  mixed: {cooperative: 0.3333333333333333, aggressive: 0.3333333333333333, indifferent: 0.3333333333333333}
  mostly_aggressive: {cooperative: 0.1, aggressive: 0.7, indifferent: 0.2}
seeds: [3000, 3001, 3002, 3003, 3004, 3005, 3006, 3007]
duration_s: 20.0
vehicles_count: 6
record_steps: false
