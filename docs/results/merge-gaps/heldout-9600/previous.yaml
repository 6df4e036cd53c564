# The previous gap choice (following the gap from the ramp's start: follow_from_x_m null) on the
# same held-out seeds 9600-9615, for the paired comparison; code frozen at c6c8818.
scenarios: [trustcbf/merge-v0]
controllers: [tactical]
mixes:
  all_cooperative: {cooperative: 1.0}
  all_indifferent: {indifferent: 1.0}
  mixed: {cooperative: 0.3333333333333333, aggressive: 0.3333333333333333, indifferent: 0.3333333333333333}
  attack: {cooperative: 0.1, aggressive: 0.7, indifferent: 0.2}
seeds: 9600-9615
duration_s: 20.0
vehicles_count: 8
env_config: {controller_config: {gaps: {follow_from_x_m: null}}}
record_steps: false
