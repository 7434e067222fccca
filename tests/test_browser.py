"""The exported HTML in a real browser: headless Chromium draws the mechanism, and it moves.

Chromium (Debian package ``chromium``) renders WebGL in software (SwiftShader).
The page is opened as ``file://...#t=T``: the exported page pauses its
animation at T [s] (see :mod:`pm_pin.psus.viz`), and ``--virtual-time-budget``
lets the scripts run before ``--screenshot``. The PNG is decoded with
matplotlib. Set ``PM_PIN_CHROMIUM`` to use another Chromium binary.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pm_pin.psus import viz

# Chromium renders the exported animation
pytestmark = pytest.mark.integration

_CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
WIDTH, HEIGHT = 800, 600
TIMEOUT_S = 60


def _chromium() -> tuple[str | None, str]:
    """(path of a Chromium binary or None, why none was found)."""
    env = os.environ.get("PM_PIN_CHROMIUM")
    if env:
        found = shutil.which(env)
        return found, f"PM_PIN_CHROMIUM={env!r} is not an executable"
    for name in _CANDIDATES:
        found = shutil.which(name)
        if found:
            return found, ""
    return None, f"none of {', '.join(_CANDIDATES)} is on PATH"


def _screenshot(browser: str, page: Path, t: float, work: Path) -> np.ndarray:
    """Render ``page#t=...`` and return the screenshot as floats in 0..1, (H, W, 3)."""
    import matplotlib.image as mpimg

    profile = work / f"profile-{t:g}-{len(list(work.iterdir()))}"
    png = work / f"shot-{t:g}-{len(list(work.iterdir()))}.png"
    cmd = [
        browser,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={profile}",
        f"--window-size={WIDTH},{HEIGHT}",
        "--virtual-time-budget=2000",
        f"--screenshot={png}",
        f"{page.as_uri()}#t={t:g}",
    ]
    # its own session, so that the browser and all its helper processes can be killed together
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
    )
    try:
        _, err = proc.communicate(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"Chromium did not finish rendering {page.name} within {TIMEOUT_S} s")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        # helpers (zygote, GPU process) left in the session after the browser exits
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert png.is_file(), f"Chromium wrote no screenshot (exit {proc.returncode}): {err[-2000:]!r}"
    img = np.asarray(mpimg.imread(png), dtype=float)[..., :3]
    assert img.shape == (HEIGHT, WIDTH, 3)
    return img


def _classes(img: np.ndarray) -> dict[str, int]:
    """Pixel counts of the leg colours (orange, green, purple) and of neutral greys.

    meshcat's background is a blue gradient (blue always the largest channel,
    red the smallest), so none of these classes can come from it.
    """
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    hi, lo = img.max(axis=-1), img.min(axis=-1)
    saturation = (hi - lo) / np.maximum(hi, 1e-6)
    return {
        "leg 1 (orange)": int(((r > g + 0.15) & (g > b + 0.10) & (r > 0.3)).sum()),
        "leg 2 (green)": int(((g > r + 0.15) & (g > b + 0.10)).sum()),
        "leg 3 (purple)": int(((b > g + 0.15) & (r > g + 0.10)).sum()),
        "grey parts": int(((saturation < 0.12) & (hi > 0.2)).sum()),
        "warning red": int(((r > 0.4) & (g < 0.3 * r) & (b < 0.3 * r)).sum()),
    }


@pytest.fixture(scope="module")
def shots(tmp_path_factory: pytest.TempPathFactory) -> dict[str, np.ndarray]:
    browser, why = _chromium()
    if browser is None:
        reason = (
            f"Chromium not found ({why}): this test renders the exported HTML in a real "
            "headless browser; install it with `apt-get install --no-install-recommends chromium`"
        )
        if os.environ.get("PM_PIN_REQUIRE_BROWSER", "") not in ("", "0"):
            pytest.fail(f"PM_PIN_REQUIRE_BROWSER is set but {reason}")
        pytest.skip(reason)
    work = tmp_path_factory.mktemp("browser")
    page = viz.write_html(work / "paper_xyz.html", "paper-xyz")
    # leg 3 passes 212.4 - 75 = 137.4 mm at t = 0.86 s: flagged at the end only
    strict = viz.write_html(
        work / "strict.html", "paper-xyz", overlays=viz.Overlays(rail_margin_m=0.075)
    )
    return {
        "start": _screenshot(browser, page, 0.0, work),
        "end": _screenshot(browser, page, 1.0, work),
        "end again": _screenshot(browser, page, 1.0, work),
        "strict start": _screenshot(browser, strict, 0.0, work),
        "strict end": _screenshot(browser, strict, 1.0, work),
    }


@pytest.mark.parametrize("when", ["start", "end"])
def test_the_mechanism_is_drawn(shots: dict[str, np.ndarray], when: str) -> None:
    img = shots[when]
    counts = _classes(img)
    # a blank or error page is one flat colour; meshcat's sky alone is a smooth gradient
    assert img.std() > 0.05, f"{when}: the page looks blank (std {img.std():.3f})"
    for name, n in counts.items():
        if name == "warning red":
            assert n < 20, f"{when}: {n} red pixels, but no leg is flagged; counts {counts}"
            continue
        need = 5000 if name == "grey parts" else 100
        assert n >= need, f"{when}: only {n} pixels of {name} (need {need}); counts {counts}"


def test_two_animation_times_differ(shots: dict[str, np.ndarray]) -> None:
    moved = np.abs(shots["start"] - shots["end"]).max(axis=-1) > 0.1
    noise = np.abs(shots["end"] - shots["end again"]).max(axis=-1) > 0.1
    # the platform tilts by 10 deg about each axis and the sliders travel 10-40 mm
    assert moved.sum() > 2000, f"t = 0 s and t = 1 s differ in only {moved.sum()} pixels"
    assert noise.sum() < 0.05 * moved.sum(), (
        f"two renders of t = 1 s differ in {noise.sum()} pixels: the seek is not deterministic"
    )


def test_a_flagged_leg_turns_red(shots: dict[str, np.ndarray]) -> None:
    """The warning sleeve's animated visibility works in the browser, not just in the file."""
    before, after = _classes(shots["strict start"]), _classes(shots["strict end"])
    assert before["warning red"] < 20, f"leg 3 is not flagged at t = 0 s yet: {before}"
    assert after["warning red"] > 200, f"leg 3 should be red at t = 1 s: {after}"
    assert after["leg 3 (purple)"] < 0.5 * before["leg 3 (purple)"], (before, after)
