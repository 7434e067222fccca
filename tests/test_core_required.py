"""CI's guard: where ``PM_PIN_REQUIRE_CORE`` is set (``.ci/run`` sets it), the compiled
core must have been built at install, so that the core's tests run rather than skip.

Without the variable there is no test here: on a machine without a C compiler the
library runs its numpy/Pinocchio path, says so once, and the core's tests skip.
"""

from __future__ import annotations

import os

from pm_pin import core
from pm_pin.core import psus

if os.environ.get("PM_PIN_REQUIRE_CORE", "") not in ("", "0"):

    def test_the_compiled_core_is_built() -> None:
        assert core.available(), f"PM_PIN_REQUIRE_CORE is set but {core.reason()}"
        assert psus.available(), f"PM_PIN_REQUIRE_CORE is set but {psus.reason()}"
