"""How docs/devices.md's picture of the operator page was made: a real run, a mouse moved by Playwright.

    .venv/bin/python docs/operator_screenshot.py docs/img/operator-page.png

It starts ``tdpc-net demo --operator web --duration 12``, opens the page in Debian's
chromium (headless), moves the mouse along a 1 Hz sine for 6 s and saves the page.
"""
import math, re, subprocess, sys, threading, time

from playwright.sync_api import sync_playwright

out = sys.argv[1]
demo = subprocess.Popen([sys.executable, "-m", "tdpc_net", "demo", "--operator", "web", "--duration", "12"],
                        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
url = None
for line in demo.stderr:
    if (m := re.search(r"operator page: (\S+)", line)):
        url = m.group(1)
    if url and line.startswith("running:"):
        break
with sync_playwright() as pw:
    browser = pw.chromium.launch(executable_path="/usr/bin/chromium", headless=True)
    page = browser.new_page(viewport={"width": 880, "height": 400})
    page.goto(url)
    box = page.locator("#track").bounding_box()
    cx, cy, half = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2, box["width"] / 2
    t0 = time.time()
    while time.time() - t0 < 6.25:       # a quarter period past 6 s: the handle at its right end
        page.mouse.move(cx + 0.4 * half * math.sin(2 * math.pi * (time.time() - t0)), cy)
        threading.Event().wait(0.005)
    page.screenshot(path=out)
    browser.close()
demo.wait(timeout=60)
