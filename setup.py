"""Build of pm_pin's compiled core (the metadata is in pyproject.toml).

One optional extension, ``pm_pin.core._kinematics``: the C kinematics of
src/pm_pin/core (plain C99) and a stub module that makes it importable. Without a
working C compiler the build prints a warning and pm_pin installs without it: the
numpy/Pinocchio path then runs (``pm_pin.core.available()`` is False).
"""

import hashlib
import sys
from glob import glob

from setuptools import Extension, setup

CORE = "src/pm_pin/core/"
flags = (
    [] if sys.platform == "win32" else ["-std=c99", "-O3", "-fno-math-errno", "-Wall", "-Wextra"]
)

# the 3-PSU/S kernel's sources, hashed into the build: pm_pin.core.psus rebuilds the
# kernel where the sources beside it differ from those the build had (an edited tree)
psus_hash = hashlib.sha256(
    b"".join(open(CORE + name, "rb").read() for name in ("pmc_psus.h", "pmc_psus.c"))
).hexdigest()

setup(
    ext_modules=[
        Extension(
            "pm_pin.core._kinematics",
            sources=[CORE + "_kinematics.c", *sorted(glob(CORE + "pmc_*.c"))],
            depends=sorted(glob(CORE + "pmc*.h")),
            define_macros=[("PMC_PSUS_SOURCE_HASH", f'"{psus_hash}"')],
            extra_compile_args=flags,
            optional=True,
        )
    ]
)
