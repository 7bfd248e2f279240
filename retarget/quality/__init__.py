"""Quality of a retargeted trajectory, measured the same way everywhere (SPEC §5).

* :mod:`retarget.quality.metrics`: limits, foot skating, ground penetration, task errors, time
  dilation (:func:`evaluate_trajectory`), and where soft tasks gave way;
* :mod:`retarget.quality.pose`: pose fidelity, the robot's segment directions against the
  performer's at the same source time (:func:`measure_pose`);
* :mod:`retarget.quality.self_collision`: signed distances between the robot's links along the
  output (:func:`measure_self_collision`).
"""

from retarget.quality.metrics import (
    CONTACT_HEIGHT,
    GIVE_WAY_ORIENTATION,
    GIVE_WAY_POSITION,
    GIVE_WAY_SPANS,
    POSITION_TOLERANCE,
    VELOCITY_TOLERANCE,
    ErrorStatistics,
    QualityMetrics,
    SkatingStatistics,
    evaluate_trajectory,
    interval_contacts,
    soft_task_give_way,
)
from retarget.quality.pose import PoseMeasure, measure_pose
from retarget.quality.self_collision import SelfCollisionMeasure, measure_self_collision

__all__ = [
    "CONTACT_HEIGHT",
    "GIVE_WAY_ORIENTATION",
    "GIVE_WAY_POSITION",
    "GIVE_WAY_SPANS",
    "POSITION_TOLERANCE",
    "VELOCITY_TOLERANCE",
    "ErrorStatistics",
    "PoseMeasure",
    "QualityMetrics",
    "SelfCollisionMeasure",
    "SkatingStatistics",
    "evaluate_trajectory",
    "interval_contacts",
    "measure_pose",
    "measure_self_collision",
    "soft_task_give_way",
]
