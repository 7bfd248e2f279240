"""Output writers, one format each: CSV, MCAP (ROS 2 messages), rerun recording; ``OutputSet`` makes
a run's outputs appear together or not at all.

The format modules are imported on use (``from retarget.writers.mcap import write_mcap``) so that
writing a CSV does not load rerun or mcap.
"""

from retarget.writers.atomic import OutputSet
from retarget.writers.csv import read_csv, write_csv

__all__ = ["OutputSet", "read_csv", "write_csv"]
