"""Benchmark against the peers: pink, mink and placo next to our ``decoupled`` and ``conventional``.

Run from the repository root, with the ``bench`` extra installed: ``python benchmarks/peers.py``.
Writes ``benchmarks/results/peers.json``, ``peers.md`` (the README section) and ``peers.png``.
The logic is in ``benchmarks/peers_lib``.
"""

from peers_lib.run import main

if __name__ == "__main__":
    main()
