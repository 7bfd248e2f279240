"""Where ``../shared/data`` is: beside the repository root, or beside a folder above it (a worktree)."""

from __future__ import annotations

from pathlib import Path

_ROOT = Path(__file__).resolve().parents[1]

#: ../shared/data/robots (the training URDFs of issue 19 and the upstream G1)
SHARED_ROBOTS = next(
    (
        d / "shared" / "data" / "robots"
        for d in _ROOT.parents
        if (d / "shared" / "data" / "robots").is_dir()
    ),
    _ROOT.parent / "shared" / "data" / "robots",
)
