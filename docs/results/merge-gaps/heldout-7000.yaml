# HELD OUT: seeds 7000-7015, never run before (tuning used seeds 0-8; the partial run of the
# previous session used 5000-5004 on an earlier design). Frozen design: commit in README.md.
scenarios: [trustcbf/merge-v0, trustcbf/merge-main-v0]
controllers: [tactical, fixed:8, none, fixed:5]
mixes: {coop: {cooperative: 1.0}, indiff: {indifferent: 1.0}, mixed: mixed, attack: mostly_aggressive}
seeds: 7000-7015
duration_s: 20.0
vehicles_count: 8
record_steps: false
