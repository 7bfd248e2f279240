"""The paper's time-space decoupled prioritized IK on a pinocchio model.

``model`` (URDF -> pinocchio, limits), ``tasks`` (frame pose / position / orientation / posture),
``constraints`` (``A Δq ≤ b T``: velocity dampers), ``solver`` (eq. 7 decoupled, eq. 6 conventional,
eq. 3 pseudo-inverse), ``timing`` (eqs. 10-11, the output grid), ``integration`` (Section IV),
``tracking`` (one step per path sample), ``qp`` (backends).
"""
