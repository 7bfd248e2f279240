"""Cost of the compiled kinematics against pinocchio's Python path, one core (prints only).

    PYTHONPATH=. taskset -c 1 python benchmarks/native_kinematics.py

Per shipped robot, the time of one forward kinematics + 6 LOCAL_WORLD_ALIGNED frame Jacobians
(the body frames an IK step uses): ``rt::Kinematics`` timed inside C++, the same through its Python
binding, and pinocchio as ``KinematicModel`` calls it (``update(q)`` = computeJointJacobians +
updateFramePlacements, then ``frame_jacobian``). Also ``integrate`` / ``difference`` per call.
"""

from __future__ import annotations

import timeit

import numpy as np

from retarget.ik.native_model import native_kinematics
from retarget.robot import load_robot

ROBOTS = ("jvrc1", "g1", "h1")
BODIES = ("pelvis", "left_foot", "right_foot", "left_hand", "right_hand", "torso")


def _per_call(statement: str, namespace: dict[str, object], number: int = 20000) -> float:
    """Best of 5 repeats, per call [µs]."""
    return min(timeit.repeat(statement, number=number, repeat=5, globals=namespace)) / number * 1e6


def main() -> None:
    """Print the table."""
    print(f"{'robot':8} {'C++ [µs]':>10} {'binding [µs]':>13} {'pinocchio [µs]':>15} {'ratio':>7}")
    for name in ROBOTS:
        robot = load_robot(name)
        model = robot.model
        fids = [model.frame_id(robot.frames[b]) for b in BODIES]
        kin = native_kinematics(model, fids)
        rng = np.random.default_rng(0)
        q = model.neutral_configuration()
        q[model.joint_q_index] = rng.uniform(model.limits.lower, model.limits.upper)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        v = 0.1 * rng.normal(size=model.nv)
        q1 = model.integrate(q, v)
        frames = np.arange(len(fids), dtype=np.int32)
        cxx = min(kin.benchmark(q, frames, 200000) for _ in range(5)) * 1e6
        ns = {"kin": kin, "model": model, "q": q, "q1": q1, "v": v, "fids": fids, "ks": range(6)}
        binding = _per_call("kin.forward(q); [kin.frame_jacobian(k) for k in ks]", ns)
        pinocchio = _per_call("model.update(q); [model.frame_jacobian(f) for f in fids]", ns)
        print(f"{name:8} {cxx:10.2f} {binding:13.2f} {pinocchio:15.2f} {pinocchio / cxx:7.1f}")
        for what, native, ref in (
            ("integrate", "kin.integrate(q, v)", "model.integrate(q, v)"),
            ("difference", "kin.difference(q, q1)", "model.difference(q, q1)"),
        ):
            a, b = _per_call(native, ns), _per_call(ref, ns)
            print(f"  {what:10} binding {a:6.2f} µs, pinocchio {b:6.2f} µs")


if __name__ == "__main__":
    main()
