"""The optional compiled part of kinematics/ (kinematics/_native.c, see kinematics/native.py).

optional=True: without a C compiler or Python headers the install still succeeds and the
pure-Python kinematics run instead (slower; the tests run both where it is built).
Everything else about the package is in pyproject.toml.
"""

import sys

from setuptools import Extension, setup

# no FMA contraction: the same roundings as the Python path; errno-free math lets the
# compiler pair sin and cos
ARGS = [] if sys.platform == "win32" else ["-O3", "-ffp-contract=off", "-fno-math-errno"]

setup(
    ext_modules=[
        Extension(
            "kinematics._native", ["kinematics/_native.c"], optional=True, extra_compile_args=ARGS
        )
    ]
)
