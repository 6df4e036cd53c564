"""``python -m trustcbf_highway.cli``: the command line."""

import sys

from trustcbf_highway.cli import main

sys.exit(main())
