"""Build of the compiled IK step and stance solve (``retarget.ik._native``); everything else is in
pyproject.toml.

They are C++ (``retarget/ik/native/``) over a vendored copy of the DAQP QP solver (MIT,
``retarget/ik/native/daqp/LICENSE``), the same version the ``daqp`` package wraps. The extension
is required: the IK step has no other implementation. Where it cannot be compiled the install
stops with one line saying what to install.
"""

import sys
from glob import glob

from pybind11.setup_helpers import Pybind11Extension, build_ext
from setuptools import setup
from setuptools.command.build_clib import build_clib

DAQP = "retarget/ik/native/daqp"
#: the flags the daqp package's own build uses
DAQP_FLAGS = ["-O3", "-fassociative-math", "-fno-signed-zeros", "-fno-trapping-math"]
#: what a failed build says
NEEDS = (
    "error: retarget's IK step (retarget.ik._native) did not compile: install a C++17 compiler "
    "and the Python headers (e.g. apt install g++ python3-dev), then install retarget again"
)


def _or_explain(run):  # type: ignore[no-untyped-def]
    """A build command's run() that ends the install with NEEDS where it fails."""

    def wrapped(self) -> None:  # type: ignore[no-untyped-def]
        try:
            run(self)
        except Exception as error:  # any compiler or distutils failure
            sys.exit(f"{NEEDS} ({type(error).__name__}: {error})")

    return wrapped


class required_build_clib(build_clib):  # noqa: N801 (a setuptools command name)
    """Builds the DAQP library the extension links."""

    run = _or_explain(build_clib.run)


class required_build_ext(build_ext):  # noqa: N801 (a setuptools command name)
    """Builds the extension."""

    run = _or_explain(build_ext.run)


setup(
    libraries=[
        (
            "retarget_daqp",
            {
                "sources": sorted(glob(f"{DAQP}/src/*.c")),
                "include_dirs": [f"{DAQP}/include"],
                "cflags": [*DAQP_FLAGS, "-fPIC"],
            },
        )
    ],
    ext_modules=[
        Pybind11Extension(
            "retarget.ik._native",
            sorted(glob("retarget/ik/native/*.cpp")),
            include_dirs=[f"{DAQP}/include", "retarget/ik/native"],
            cxx_std=17,
            extra_compile_args=["-O3"],
        )
    ],
    cmdclass={"build_ext": required_build_ext, "build_clib": required_build_clib},
)
