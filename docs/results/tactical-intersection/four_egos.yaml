scenarios: [trustcbf/intersection-v0]
controllers: [tactical]
mixes:
  all_cooperative: {cooperative: 1.0}
seeds: [3000, 3001, 3002, 3003, 3004, 3005, 3006, 3007]
duration_s: 20.0
vehicles_count: 6
env_config: {controlled_vehicles: 4}
record_steps: false
