# The order variants of the gap choice (from x = 225 m), frozen at c6c8818; seeds 9600-9615.
scenarios: [trustcbf/merge-v0]
controllers: [tactical-optimistic, tactical-pessimistic, tactical-oracle]
mixes:
  mixed: {cooperative: 0.3333333333333333, aggressive: 0.3333333333333333, indifferent: 0.3333333333333333}
  attack: {cooperative: 0.1, aggressive: 0.7, indifferent: 0.2}
seeds: 9600-9615
duration_s: 20.0
vehicles_count: 8
record_steps: false
