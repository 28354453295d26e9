"""nnpolicy: nearest-neighbour policies for continuous control, and the tasks to test them on.

Importing the package registers the ``nnpolicy/...`` Gymnasium environments.
"""

from nnpolicy.envs import TASKS, ActionRepeat

__version__ = "0.1.0"

__all__ = ["TASKS", "ActionRepeat", "__version__"]
