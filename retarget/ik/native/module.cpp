// The compiled part of retarget: kinematics (kinematics.hpp), the IK step (step.hpp) and the
// stance solve (stance.hpp), the capsule clearances of a trajectory (clearance.cpp), the solved
// path sampled on the output grid (grid.cpp), the batched SO(3) exponential (lie_bindings.cpp).
#include <pybind11/pybind11.h>

namespace py = pybind11;

void bind_kinematics(py::module_& m);
void bind_step(py::module_& m);
void bind_stance(py::module_& m);
void bind_clearance(py::module_& m);
void bind_grid(py::module_& m);
void bind_lie(py::module_& m);

PYBIND11_MODULE(_native, m) {
    m.doc() =
        "Compiled kinematics, IK step and stance solve of retarget "
        "(retarget/ik/native_step.py, retarget/robot/stance.py)";
    bind_kinematics(m);
    bind_step(m);
    bind_stance(m);
    bind_clearance(m);
    bind_grid(m);
    bind_lie(m);
}
