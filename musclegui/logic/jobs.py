"""Long work, handed out as :class:`Job` objects, without Qt.

``compute`` runs anywhere (the window runs it on a worker thread) and touches nothing shared,
``apply`` runs on the thread that owns the scene. :attr:`Session.submit
<musclegui.logic.session.Session.submit>` decides where jobs run; by default
(:func:`run_job_now`) they run at once on the calling thread.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


@dataclass
class Job:
    """Work to run off the GUI thread.

    Attributes
    ----------
    title : str
        What it does, for messages.
    compute : callable () -> object
        Runs on any thread; uses only what it was given.
    apply : callable (object) -> None
        Runs on the scene's thread with compute's return value.
    failed : callable (Exception) -> None
        Runs on the scene's thread when compute raised.
    supersedes : hashable or None
        Jobs with the same value replace each other: a newer one drops an
        older one that has not started (a cut of an outline edited again, an
        older autosave snapshot). The dropped job is neither computed nor
        delivered.
    """

    title: str
    compute: Callable[[], object]
    apply: Callable[[object], None]
    failed: Callable[[Exception], None]
    supersedes: object = None


def run_job_now(job: Job) -> None:
    """Run a job on the calling thread (the default :attr:`Session.submit`)."""
    try:
        out = job.compute()
    except Exception as exc:  # noqa: BLE001 - handed to the job's own handler
        job.failed(exc)
    else:
        job.apply(out)
