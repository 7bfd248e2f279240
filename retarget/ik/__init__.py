"""The paper's time-space decoupled prioritized IK on a pinocchio model.

``model`` (URDF -> pinocchio, limits), ``tasks`` (frame pose / position / orientation / posture:
their targets), ``constraints`` (``A Δq ≤ b T`` velocity dampers: their parameters), ``settings``
(``SolverSettings``, the carried ``SolverState``), ``native/`` (the compiled step, the one
implementation: every task and constraint kind's rows, the decoupled QP of eq. 7, the corrections,
the path loop), ``native_step`` (its Python driver), ``solver`` (``PrioritizedIK``: eq. 7 compiled,
the baselines eq. 6 / eq. 3 of ``baselines`` over the compiled rows), ``tracking`` (a path of
steps), ``path`` (step and path results), ``timing`` (eqs. 10-11, the output grid),
``integration`` (Section IV), ``qp`` (backends).
"""
