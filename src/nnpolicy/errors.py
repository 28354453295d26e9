"""The one exception type that user-facing code raises for bad input."""


class NNPolicyError(ValueError):
    """A problem the user can fix: the message names it and says how."""
