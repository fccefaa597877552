"""A person in the browser (docs/devices.md): the operator page drives a real run, in headless Chromium.

The test opens the page the demo serves, moves the mouse along a 1 Hz sine for
10 s, and reads the saved recording back: the command follows the mouse, the
page → master latency is small, the slave follows the master with the profile's
delay, and the run is stable and passive.
"""

from __future__ import annotations

import json
import math
import shutil
import threading
import time

import numpy as np
import pytest

from realrun import verified

pytestmark = pytest.mark.realtime      # real processes over real Zenoh (tests/conftest.py)

SINE_HZ, MOVE_S = 1.0, 10.0
#: the mouse's sine, as a fraction of the track's half width (the page's ±0.05 m)
AMPLITUDE = 0.4
RANGE_M = 0.05


def move_along_a_sine(page, t_start_ns: int) -> list[tuple[int, int, float]]:
    """From ``t_start_ns`` (realtime) on, the mouse on the track along the sine for MOVE_S: (when the move was
    sent, when the browser had taken it, x_m)."""
    box = page.locator("#track").bounding_box()
    cx, cy, half = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2, box["width"] / 2
    threading.Event().wait(max(t_start_ns - time.time_ns(), 0) / 1e9)
    moved = []
    while (t := time.time_ns()) < t_start_ns + MOVE_S * 1e9:
        s = AMPLITUDE * math.sin(2 * math.pi * SINE_HZ * (t - t_start_ns) / 1e9)
        page.mouse.move(cx + s * half, cy)         # returns once the page has been given the event
        moved.append((t, time.time_ns(), s * RANGE_M))
        threading.Event().wait(0.005)
    return moved


def lag_s(a: np.ndarray, b: np.ndarray, dt_s: float, max_s: float) -> float:
    """The shift of ``b`` behind ``a`` that correlates them best (both sampled every ``dt_s``)."""
    a, b = a - a.mean(), b - b.mean()
    shifts = range(int(max_s / dt_s))
    return dt_s * max(shifts, key=lambda k: float(np.dot(a[: len(a) - k], b[k:])))


def test_a_person_in_the_browser_drives_the_run(demo, tmp_path):
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("Debian's chromium is missing (apt-get install chromium): the browser test needs a browser")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is missing (pip install -e '.[test]')")
    save = tmp_path / "run.rrd"
    d = demo("--operator", "web", "--duration", "13", "--json", "--save", str(save), "--out", str(tmp_path / "out"))
    url = d.wait_line(r"operator page: (http://127\.0\.0\.1:\d+/)", timeout=60).group(1)
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, headless=True)
        try:
            page = browser.new_page(viewport={"width": 900, "height": 420})
            page.goto(url)
            page.wait_for_function("document.getElementById('status').textContent === 'connected'"
                                   " || document.getElementById('status').textContent.startsWith('tick')")
            t0 = int(d.wait_line(r"^running: t0 = (\d+) ns", timeout=60).group(1))
            moved = move_along_a_sine(page, t0 + 1_000_000_000)
        finally:
            browser.close()
    rc, out = d.finish(timeout=60)
    m = json.loads(out)
    assert rc == 0 and m["stable"] and m["passive"], m.get("events")
    op = m["operator"]
    assert op["invalid"] == 0 and op["received"] >= 0.9 * len(moved)       # every sample the page sent
    assert op["latency_us"]["p50"] <= 20_000                                # page → master, on loopback
    rec = verified(save)
    intent = rec.series["/operator/intent"]
    stamp, x_cmd = intent["@wall_ns"], intent["x_cmd_m"]
    # the command follows the mouse: at each sample's page stamp, where the mouse was last moved to — the
    # move taken by then, or the one under way, which the page may or may not have had (a move takes the
    # browser 12 ms at its median here, 33 ms p99: against the move sent alone, 1.06 mm rms, the bound 1 mm)
    sent_t, taken_t, sent_x = (np.array(c) for c in zip(*moved))
    inside = (stamp > sent_t[0] + 50e6) & (stamp < sent_t[-1])
    taken = sent_x[np.searchsorted(taken_t, stamp[inside]) - 1]
    under_way = sent_x[np.searchsorted(sent_t, stamp[inside]) - 1]
    err = np.where(np.abs(x_cmd[inside] - taken) <= np.abs(x_cmd[inside] - under_way),
                   x_cmd[inside] - taken, x_cmd[inside] - under_way)
    assert inside.sum() > 500 and np.sqrt(np.mean(err ** 2)) < 0.05 * AMPLITUDE * RANGE_M
    # the master device moves with the mouse (the hand model's resonance, ~1.1 Hz, amplifies it: the
    # paper's operator); the slave is sent it and applies it the profile's delay later, D ticks after
    # the master's tick, and its arm follows the command it applies (what the passivity controller left
    # of it: docs/devices.md, "Measured")
    cols_m, cols_s = rec.columns("master"), rec.columns("slave")
    dt_s, D = 0.01, m["playout_ticks"]
    sel = slice(int(2.0 / dt_s), int(11.0 / dt_s))
    v_m = cols_m["v_m_mps"][sel]
    spectrum = np.abs(np.fft.rfft(v_m - v_m.mean()))
    assert abs(np.fft.rfftfreq(len(v_m), dt_s)[np.argmax(spectrum)] - SINE_HZ) <= 0.15
    applied = cols_s["applied_n"] >= 0
    n_applied = cols_s["applied_n"][applied]
    assert np.all(cols_s["v_m_mps"][applied] == cols_m["v_m_mps"][n_applied])      # the master's own v_m
    assert np.median(cols_s["m"][applied] - n_applied) == D == round(0.2 / dt_s) + 1
    assert lag_s(cols_s["v_sd_mps"][sel], cols_s["v_s_mps"][sel], dt_s, 0.2) <= 0.05     # the arm's PI loop
