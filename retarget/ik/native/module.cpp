#include <pybind11/pybind11.h>
#include <pybind11/numpy.h>
extern "C" {
#include "api.h"
}
namespace py = pybind11;
void bind_kinematics(py::module_& m);
PYBIND11_MODULE(_native, m) {
    m.doc() = "Compiled IK step of retarget";
    m.def("version", []() { return 1; });
    bind_kinematics(m);
}
