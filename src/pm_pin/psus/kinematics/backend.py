"""Which code runs the kinematics, and the compiled kernel's geometry.

The compiled core's 3-PSU/S kernel (``pm_pin/core/pmc_psus.c``, built at install) takes
the geometry as a struct: :func:`kernel_for` fills it from a
:class:`~pm_pin.psus.geometry.Geometry` in [m]. The same C source serves LinuxCNC:
:func:`constants_header` writes the struct of a parameter set in [mm] as a C header,
and :func:`kinematics_c_source` the component's whole kinematics (the header, the
kernel's source and the names the component's glue calls).

Backends (``backend=`` of :class:`~pm_pin.psus.mechanism.Mechanism` and
:class:`~pm_pin.psus.closed_form.ClosedFormKinematics`): ``"c"`` the compiled kernel,
``"python"`` the numpy reference (the same iterations, to 1e-12), ``"auto"`` (the
default) the compiled one where it is built.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from pm_pin import validate
from pm_pin.core import psus as cpsus
from pm_pin.errors import InvalidArgument, InvalidParameters
from pm_pin.psus.kinematics.results import FK_TOL

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.psus.geometry import Geometry
    from pm_pin.psus.params import MechanismParams

Backend = Literal["auto", "c", "python"]
BACKENDS = ("auto", "c", "python")

#: LinuxCNC's forward kinematics: convergence threshold on the rod-length residual [mm].
FK_TOLERANCE_MM = 1e-10
#: LinuxCNC's forward kinematics: Newton iteration cap per attempt.
FK_MAX_ITERATIONS = 20
#: LinuxCNC: slack allowed at the rail ends for rounding [mm].
RAIL_TOLERANCE_MM = 1e-9
#: Codes of the C kinematics (negative, as LinuxCNC expects), as in pmc_psus.h.
ERROR_CODES: dict[str, int] = {k: v for k, v in cpsus.CODES.items() if k != "OK"}


def resolve_backend(backend: str) -> Literal["c", "python"]:
    """``"c"`` or ``"python"`` for a requested backend; ``"c"`` where the compiled kernel
    is unavailable is refused with the reason."""
    validate.choice(backend, "backend", BACKENDS)
    if backend == "python":
        return "python"
    if cpsus.available():
        return "c"
    if backend == "c":
        raise InvalidArgument(
            "backend",
            f"'c' needs the compiled core, which is unavailable ({cpsus.reason()}); "
            "use 'auto' or 'python'",
        )
    return "python"


def kernel_for(
    geometry: Geometry, branch: tuple[int, int, int] | np.ndarray, home_det_sign: int
) -> cpsus.PsusKernel:
    """The compiled kernel on ``geometry`` [m] with the IK ``branch`` of its working mode."""
    g = geometry
    st = cpsus.psus_struct(
        g.a,
        g.center - g.B,
        g.rail_unit,
        g.rod_lengths.tolist(),
        g.rail_length.tolist(),
        [float(b) for b in branch],
        home_det_sign,
        rot_tol=validate.ROTATION_TOL,
        fk_tol=FK_TOL,
    )
    return cpsus.PsusKernel(st)


def _c(x: float) -> str:
    """A double as C source, full precision (``%.17g``)."""
    if not np.isfinite(x):
        raise ValueError(f"cannot write non-finite number {x!r} into C source")
    text = f"{float(x):.17g}"
    return text if any(ch in text for ch in ".eE") else text + ".0"


def _vec(v: np.ndarray | list[float]) -> str:
    return "{" + ", ".join(_c(x) for x in np.asarray(v, dtype=float).ravel()) + "}"


def constants_header(
    params: MechanismParams | None = None,
    name: str = "pmk_geometry",
    fk_tol_mm: float = FK_TOLERANCE_MM,
) -> str:
    """The C header that defines ``static const pmc_psus <name>``, the geometry of
    ``params`` (default: the paper's) in [mm], for a program that compiles
    ``pmc_psus.c`` itself (a LinuxCNC component): include ``pmc_psus.h`` first.

    As-built parameters go in as they are (anchors, rail directions, centre and rod
    lengths per leg, the slider zero offsets z_i between travels and joints). Numbers
    are printed with ``%.17g``.
    """
    from pm_pin.psus.kinematics.ik import home_det_sign
    from pm_pin.psus.params import MechanismParams

    p = MechanismParams() if params is None else params
    g = p.geometry
    sign = home_det_sign(g, p.ik_branch)
    if sign == 0:
        raise InvalidParameters("geometry", "the home pose does not assemble")
    mm = 1e3
    fields = [
        ("a", g.a * mm, "platform anchors a_i [mm]"),
        ("c", (g.center - g.B) * mm, "c_i = O1 - B_i [mm]"),
        ("u", g.rail_unit, "unit rail directions u_i"),
        ("L", g.rod_lengths * mm, "rod lengths L_i [mm]"),
        ("rail", g.rail_length * mm, "rail lengths [mm]"),
        ("branch", [float(b) for b in p.ik_branch], "IK branch per leg"),
        ("zero", np.asarray(p.slider_zero_offset) * mm, "slider zeros z_i [mm]: q = s - z"),
    ]
    lines = [
        "/* The pm_pin 3-PSU/S geometry for pmc_psus.c, generated from its MechanismParams:",
        " * do not edit, regenerate. Units [mm] and [deg]. */",
        f"static const pmc_psus {name} = {{",
    ]
    for key, value, what in fields:
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 2:
            text = "{" + ", ".join(_vec(row) for row in arr) + "}"
        else:
            text = _vec(arr)
        lines.append(f"    .{key} = {text}, /* {what} */")
    lines += [
        f"    .ik_slack = {_c(RAIL_TOLERANCE_MM)},",
        f"    .travel_slack = {_c(RAIL_TOLERANCE_MM)},",
        f"    .rot_tol = {_c(validate.ROTATION_TOL)},",
        f"    .fk_tol = {_c(fk_tol_mm)}, /* rod-length residual [mm] */",
        f"    .fk_max_iter = {FK_MAX_ITERATIONS},",
        f"    .home_det_sign = {sign}, /* sign of det K in the working mode */",
        "};",
    ]
    return "\n".join(lines) + "\n"


def write_constants_header(
    path: str | Path, params: MechanismParams | None = None, name: str = "pmk_geometry"
) -> Path:
    """Write :func:`constants_header` of ``params`` to ``path``; returns the path."""
    out = Path(path)
    out.write_text(constants_header(params, name), encoding="utf-8")
    return out


def kernel_sources() -> tuple[str, str]:
    """The text of ``pmc_psus.h`` and ``pmc_psus.c`` as installed with the package."""
    here = Path(cpsus.__file__).resolve().parent
    return (
        (here / "pmc_psus.h").read_text(encoding="utf-8"),
        (here / "pmc_psus.c").read_text(encoding="utf-8"),
    )


def kinematics_c_source(
    params: MechanismParams | None = None, fk_tol_mm: float = FK_TOLERANCE_MM
) -> str:
    """The LinuxCNC component's kinematics as one C text: the kernel (``pmc_psus.h`` and
    ``pmc_psus.c``, every function static, the batch and dynamics parts left out), the
    geometry of ``params`` (:func:`constants_header`) and the names its glue calls:
    ``pmk_ik_deg(abc, q, &leg)`` (angles [deg] to joints [mm]), ``pmk_fk_deg(q, abc,
    &iterations)`` (joints to angles, Newton from the guess in ``abc``, then once from
    home; working mode only) and ``PMK_OK``; codes in :data:`ERROR_CODES`. Include
    ``<math.h>`` (or LinuxCNC's ``rtapi_math.h``) before this text.
    """
    header, source = kernel_sources()
    source = source.replace('#include "pmc_psus.h"', "/* pmc_psus.h: above */")
    return "\n".join(
        [
            "/* ---- pm_pin kinematics: pm_pin/core/pmc_psus.h, pmc_psus.c, the geometry ---- */",
            "#define PMC_PSUS_STATIC",
            "#define PMC_PSUS_SERVO_ONLY",
            "#define PMC_PSUS_NO_MATH_H",
            header,
            source,
            constants_header(params, "pmk_geometry", fk_tol_mm),
            "#define PMK_OK PMC_PSUS_OK",
            "#define pmk_ik_deg(abc, q, leg) pmc_psus_ik_deg(&pmk_geometry, (abc), (q), (leg))",
            "#define pmk_fk_deg(q, abc, it) pmc_psus_fk_deg(&pmk_geometry, (q), (abc), (it))",
            "/* ------------------------------------------------------ end of pm_pin kinematics */",
            "",
        ]
    )
