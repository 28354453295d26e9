"""``python -m nnpolicy.cli``: the ``nnpolicy`` command."""

import sys

from nnpolicy.cli import main

sys.exit(main())
