# held-out seeds 5000-5004: main-road ego with ramp cars merging in front of it
scenarios: [trustcbf/merge-main-v0]
controllers: [tactical]
mixes: {coop: {cooperative: 1.0}, indiff: {indifferent: 1.0}}
seeds: 5000-5004
duration_s: 20.0
vehicles_count: 8
record_steps: false
