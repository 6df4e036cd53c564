# HELD OUT, ablations of who decides (every car trusted / distrusted / ground-truth labels):
# seeds 7000-7003 only (a subset of the main run's 7000-7015) and only the mixed and attack-heavy
# mixes (where trust decides anything), cut for machine time.
scenarios: [trustcbf/merge-v0, trustcbf/merge-main-v0]
controllers: [tactical-optimistic, tactical-pessimistic, tactical-oracle]
mixes: {mixed: mixed, attack: mostly_aggressive}
seeds: 7000-7003
duration_s: 20.0
vehicles_count: 8
record_steps: false
