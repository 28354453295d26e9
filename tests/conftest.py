import os

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import nnpolicy  # noqa: E402,F401  registers the tasks
