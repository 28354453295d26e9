"""The paper's five sparse tasks (and helpers) as Gymnasium environments."""

from nnpolicy.envs.registry import NAMESPACE, TASKS, TaskSpec, register_tasks
from nnpolicy.envs.wrappers import ActionRepeat

register_tasks()

__all__ = ["NAMESPACE", "TASKS", "ActionRepeat", "TaskSpec", "register_tasks"]
