"""Control core, independent of highway-env: trust metric, rate-tunable α, CBF rows, QP solving
and :class:`TrustCBFController` (Algorithm 1 of the paper)."""
