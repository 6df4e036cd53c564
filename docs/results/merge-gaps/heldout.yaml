scenarios: [trustcbf/merge-v0]
controllers: [tactical, tactical-optimistic, tactical-pessimistic, tactical-oracle]
mixes: {coop: {cooperative: 1.0}, indiff: {indifferent: 1.0}, mixed: mixed, attack: mostly_aggressive}
duration: 20.0
vehicles: 8
