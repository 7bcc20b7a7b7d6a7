"""One-shot imitation: track a demonstration shown once, with no actions and
no reward.

A demonstration (:mod:`~sapsom_rs.imitation.demo`) is a sequence of
observations; its model states become a :class:`sapsom_rs.Trajectory`,
tracked on the learned model by :meth:`sapsom_rs.SapSom.tracker`
(time-varying LQR, or the search over the moving window of targets), in the
episodes of :mod:`~sapsom_rs.imitation.loop` (optionally guarded by the
task's planner for its goal, :class:`~sapsom_rs.imitation.loop.Guard`), scored by
:mod:`~sapsom_rs.imitation.metrics`. :mod:`~sapsom_rs.imitation.run` is
``sapsom imitate``.
"""

from sapsom_rs.imitation.demo import Demonstration, DemonstrationError, load
from sapsom_rs.imitation.loop import ALIGNMENTS, Alignment, Guard, Imitation, imitate
from sapsom_rs.imitation.metrics import QUANTITIES, score

__all__ = [
    "ALIGNMENTS",
    "QUANTITIES",
    "Alignment",
    "Demonstration",
    "DemonstrationError",
    "Guard",
    "Imitation",
    "imitate",
    "load",
    "score",
]
