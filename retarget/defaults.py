"""Defaults shared by the command line, the run options and the solver, written once.

No imports: the command line reads these at start-up, before any numerical module is loaded.
"""

from __future__ import annotations

from typing import Final

#: ``α/β``: leaving a soft task's path costs 10⁴ times more than slowing down (SPEC §1). The
#: solver's ``SolverSettings.slack_weight`` ``α`` defaults to this times its ``time_weight``
#: ``β = 1``; ``--deviation-cost`` and ``RunOptions.deviation_cost`` set it for a run.
DEFAULT_DEVIATION_COST: Final = 1e4

__all__ = ["DEFAULT_DEVIATION_COST"]
