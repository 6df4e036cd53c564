# held-out seeds 5000-5004: who decides the gap (trust vs everyone trusted / distrusted / labels)
scenarios: [trustcbf/merge-v0]
controllers: [tactical-optimistic, tactical-pessimistic]
mixes: {mixed: mixed}
seeds: 5000-5004
duration_s: 20.0
vehicles_count: 8
record_steps: false
