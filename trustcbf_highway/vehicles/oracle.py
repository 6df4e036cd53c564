"""Ground-truth trust for the ``tactical-oracle`` ablation — NOT DEPLOYABLE (docs/tactical.md).

The oracle reads the hidden behaviour labels of the traffic and turns them into the trust the
tactical layer would need to order every conflict right: cooperative +1, aggressive −1,
indifferent (and other egos, and anything unlabelled) 0. It is an upper bound on what trust can
give the layer, never a default, and the **only** control code in the package that reads labels
(``tests/vehicles/test_oracle.py`` checks the others do not).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["ORACLE_TRUST", "oracle_trust"]

#: Trust per ground-truth label.
ORACLE_TRUST = {"cooperative": 1.0, "aggressive": -1.0, "indifferent": 0.0}


def oracle_trust(cars: Sequence[Any]) -> np.ndarray:
    """ρ (m,) from the cars' ground-truth ``label`` attribute (0 for unknown labels)."""
    return np.array([ORACLE_TRUST.get(str(getattr(c, "label", "")), 0.0) for c in cars], float)
