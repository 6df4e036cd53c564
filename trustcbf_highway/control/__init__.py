"""Control core, independent of highway-env: the control-affine ego abstractions (``dynamics``),
trust metric, rate-tunable α, CBF rows, QP solving and :class:`TrustCBFController` (Algorithm 1
of the paper). It imports numpy, the solvers and the package's errors only."""
