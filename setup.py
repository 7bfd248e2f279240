"""Build of the compiled IK step and stance solve (``retarget.ik._native``); everything else is in
pyproject.toml.

They are C++ (``retarget/ik/native/``) over a vendored copy of the DAQP QP solver (MIT,
``retarget/ik/native/daqp/LICENSE``), the same version the ``daqp`` package wraps. The extension is
optional: where it cannot be compiled the pure-Python code runs instead (slower, same results).
"""

from glob import glob

from pybind11.setup_helpers import Pybind11Extension, build_ext
from setuptools import setup
from setuptools.command.build_clib import build_clib

DAQP = "retarget/ik/native/daqp"
#: the flags the daqp package's own build uses
DAQP_FLAGS = ["-O3", "-fassociative-math", "-fno-signed-zeros", "-fno-trapping-math"]


class optional_build_clib(build_clib):  # noqa: N801 (a setuptools command name)
    """Builds the DAQP library; where it cannot (no C compiler), says so and lets the install go
    on: the extension, which links it, is optional too and is then skipped."""

    def run(self) -> None:
        try:
            super().run()
        except Exception as error:  # any compiler or distutils failure
            print(f"warning: DAQP not compiled ({error}); retarget will use its Python IK step")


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
            optional=True,
        )
    ],
    cmdclass={"build_ext": build_ext, "build_clib": optional_build_clib},
)
