"""How hard is a task once optimisation is out of the picture: ``nnpolicy probe``.

``probe`` runs uniform random exploration, NN-1, NN-2 and (with ``nnpolicy[baselines]``)
PPO on one task at one budget of environment steps, over several seeds
(``nnpolicy.probe.run``), and writes the task's difficulty card from the files those runs
leave (``nnpolicy.probe.card``); ``write_card`` redraws a card from a probe folder alone.
``nnpolicy.probe.modes`` chooses what one ``nnpolicy probe`` call does (a task, a suite, an
export) and redraws any probe folder's pages from its files (``nnpolicy report``).
"""

from nnpolicy.probe.card import SOLVED, VERDICTS, card_data, verdict, write_card
from nnpolicy.probe.run import STICKY_LEVELS, ProbeSettings, plan_probe, probe, read_settings

__all__ = [
    "SOLVED",
    "STICKY_LEVELS",
    "VERDICTS",
    "ProbeSettings",
    "card_data",
    "plan_probe",
    "probe",
    "read_settings",
    "verdict",
    "write_card",
]
