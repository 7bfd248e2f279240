"""The benchmarks' results log: a benchmark's table printed and appended to its file under results/."""

from __future__ import annotations

from pathlib import Path


def print_and_append(text: str, path: Path) -> None:
    """Print ``text`` and append it, followed by a blank line, to the results file ``path``."""
    print(text)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a", encoding="utf-8") as stream:
        stream.write(text + "\n")
