"""The two nearest-neighbour policies of the paper, and what they share."""

from nnpolicy.policies.base import NNPolicy, PredictState
from nnpolicy.policies.buffer import Buffer
from nnpolicy.policies.config import NNConfig
from nnpolicy.policies.nn1 import NN1
from nnpolicy.policies.nn2 import NN2, state_histories
from nnpolicy.policies.protocol import METRIC_COLUMNS, EvaluationResult

POLICY_CLASSES: dict[str, type[NNPolicy]] = {"nn1": NN1, "nn2": NN2}

__all__ = [
    "METRIC_COLUMNS",
    "NN1",
    "NN2",
    "POLICY_CLASSES",
    "Buffer",
    "EvaluationResult",
    "NNConfig",
    "NNPolicy",
    "PredictState",
    "state_histories",
]
