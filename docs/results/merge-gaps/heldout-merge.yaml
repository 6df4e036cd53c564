# held-out seeds 5000-5004 (never run before); tuning/development used seeds 0-19
scenarios: [trustcbf/merge-v0]
controllers: [tactical]
mixes: {coop: {cooperative: 1.0}, indiff: {indifferent: 1.0}, mixed: mixed, attack: mostly_aggressive}
seeds: 5000-5004
duration_s: 20.0
vehicles_count: 8
record_steps: false
