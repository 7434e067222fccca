"""The LinuxCNC component's C kinematics: the old import path of
:mod:`pm_pin.psus.kinematics.backend`'s writer.

The C is the compiled core's 3-PSU/S kernel (``pm_pin/core/pmc_psus.c`` and ``.h``),
compiled into the component with the parameter set's constants header
(:func:`~pm_pin.psus.kinematics.backend.constants_header`, [mm] and [deg]);
:func:`kinematics_c_source` gives all of it as one text. No C is held here.
"""

from __future__ import annotations

from pm_pin.psus.kinematics.backend import (
    ERROR_CODES,
    FK_MAX_ITERATIONS,
    FK_TOLERANCE_MM,
    RAIL_TOLERANCE_MM,
    constants_header,
    kinematics_c_source,
    write_constants_header,
)

__all__ = [
    "ERROR_CODES",
    "FK_MAX_ITERATIONS",
    "FK_TOLERANCE_MM",
    "RAIL_TOLERANCE_MM",
    "constants_header",
    "kinematics_c_source",
    "write_constants_header",
]
