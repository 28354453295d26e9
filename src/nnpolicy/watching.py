"""A run's saved policy watched: diagnosed (``nnpolicy diagnose``), filmed (``nnpolicy video``),
and a study's default runs diagnosed (``nnpolicy ablate``).

The episodes are run by ``nnpolicy.experiments`` (``diagnose``, ``filming``) and what they gave
is drawn and written by ``nnpolicy.analysis`` (``diagnostics``, ``frames``, ``ablation_report``),
which runs nothing; this module passes the one's measurements to the other's writers.
"""

from __future__ import annotations

from pathlib import Path

from nnpolicy.analysis.ablation_report import write_diagnoses
from nnpolicy.analysis.diagnostics import write_diagnosis
from nnpolicy.analysis.frames import check_video, write_video
from nnpolicy.experiments.ablations import Study
from nnpolicy.experiments.diagnose import Diagnosis, diagnose_saved, diagnose_study
from nnpolicy.experiments.filming import film_run
from nnpolicy.validation import Field, check_value

__all__ = ["diagnose_run", "diagnose_study_runs", "write_run_video"]


def diagnose_run(run: Path, episodes: int = 200, out: Path | None = None) -> tuple[Diagnosis, Path]:
    """Diagnose the saved policy of the run folder ``run`` on ``episodes`` evaluation episodes,
    holding the run's lock, and write ``diagnosis.json`` (every episode) and ``diagnosis.png`` in
    ``out`` (default ``run/diagnosis``); the diagnosis and the folder written.
    """
    folder = out if out is not None else run / "diagnosis"

    def write(diagnosis: Diagnosis, iterations: int) -> Diagnosis:
        write_diagnosis(
            diagnosis, folder / "diagnosis.json", folder / "diagnosis.png", iterations=iterations
        )
        return diagnosis

    return diagnose_saved(run, episodes, write), folder


def diagnose_study_runs(out: Path, study: Study) -> list[Path]:
    """Diagnose the final policy of each default run of seed 0 of the study in ``out`` (needs
    its checkpoint) and write what ``write_study_report`` shows of it; the figures written.
    """
    return write_diagnoses(out, diagnose_study(out, study))


def write_run_video(
    run: Path, out: Path, *, episodes: int = 1, fps: int = 30, size: int = 240
) -> tuple[Path, list[str]]:
    """Film the saved policy of the run folder ``run`` on its first ``episodes`` evaluation
    episodes, one after the other, into ``out`` (.mp4 or .gif); the file and each episode's
    outcome (``success`` or ``failure``).
    """
    check_value(episodes, Field("int", minimum=1, maximum=1000), "--episodes")
    check_video(out, fps)
    frames, outcomes = film_run(run, episodes=episodes, size=size)
    return write_video(frames, out, fps=fps), outcomes
