"""Stage 5: the ``Trajectory`` (and the report) written as files.

The writers' orchestration (which formats, one failing writer losing only its own file, the
report written last) is :func:`retarget.writers.outputs.write_outputs`; this stage is that call.
The writers see only the finished trajectory.
"""

from __future__ import annotations

from retarget.writers.outputs import root_link, write_outputs

__all__ = ["root_link", "write_outputs"]
