"""``python -m trustcbf_highway``: the ``trustcbf-highway`` command line (:mod:`trustcbf_highway.cli`)."""

from __future__ import annotations

import sys

from trustcbf_highway.cli import main

if __name__ == "__main__":
    sys.exit(main())
