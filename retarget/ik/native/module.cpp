// The compiled part of retarget: kinematics (kinematics.hpp) and the IK step (step.hpp).
#include <pybind11/pybind11.h>

namespace py = pybind11;

void bind_kinematics(py::module_& m);
void bind_step(py::module_& m);

PYBIND11_MODULE(_native, m) {
    m.doc() = "Compiled kinematics and IK step of retarget (see retarget/ik/native_step.py)";
    bind_kinematics(m);
    bind_step(m);
}
