"""How the README's pictures were made: one PNG per blueprint tab of a recording, headless.

    apt-get install -y mesa-vulkan-drivers        # the viewer renders on the CPU (lavapipe)
    tdpc-net demo --save demo.rrd
    .venv/bin/python docs/screenshot.py demo.rrd docs/img [1600x1000] [PORT]

It starts ``rerun --headless`` on the file, then for every tab of the blueprint
makes it active, collapses the side panels, puts the time cursor at the end and
saves a screenshot through ``rerun.experimental.ViewerClient`` (rerun-sdk 0.41).
"""
import copy, subprocess, sys, time, os
from rerun.experimental import ViewerClient

rrd, outdir = sys.argv[1], sys.argv[2]
size = sys.argv[3] if len(sys.argv) > 3 else "1600x1000"
port = int(sys.argv[4]) if len(sys.argv) > 4 else 9877
rerun = os.path.join(os.path.dirname(sys.executable), "rerun")
t0 = time.time()
proc = subprocess.Popen([rerun, "--headless", "--bind", "127.0.0.1", "--port", str(port), "--window-size", size, rrd],
                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
try:
    c = None
    for _ in range(60):                      # wait for gRPC + recording
        try:
            c = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
            s = c.get_state()
            if s.recordings and not s.loading and s.recordings[0].timelines:
                break
        except Exception:
            pass
        time.sleep(0.5)
    rec = s.recordings[0]
    tl = next(t for t in rec.timelines if t.name == (rec.current_timeline or "time"))
    time.sleep(3)                            # let start-up toast notifications fade
    bp = c.get_blueprint().blueprint
    root = next(k for k, v in bp.items() if v.get("ContainerBlueprint", {}).get("container_kind") == "Tabs")
    for tab in bp[root]["ContainerBlueprint"]["contents"]:
        name = bp[tab]["ContainerBlueprint"].get("display_name", tab.rsplit("/", 1)[-1])
        nb = copy.deepcopy(bp)
        nb[root]["ContainerBlueprint"]["active_tab"] = tab
        nb["/blueprint_panel"] = {"PanelBlueprint": {"state": "Collapsed"}}
        nb["/selection_panel"] = {"PanelBlueprint": {"state": "Collapsed"}}
        nb.setdefault("/time_panel", {}).setdefault("TimePanelBlueprint", {})["state"] = "Collapsed"
        c.set_blueprint(nb, of="recording")
        if tl.time_type == "duration":
            c.set_time(tl.name, duration=tl.end / 1e9, play_state="paused")
        else:
            c.set_time(tl.name, sequence=tl.end, play_state="paused")
        time.sleep(1.5)                      # let lazily-fetched chunks arrive and plots auto-fit
        fn = os.path.join(outdir, "tab_" + "".join(ch if ch.isalnum() else "_" for ch in name).strip("_").lower() + ".png")
        c.save_screenshot(fn)
        print(f"{fn}  ({time.time()-t0:.1f}s)")
finally:
    import signal
    os.killpg(proc.pid, signal.SIGTERM); proc.wait(10)  # venv/bin/rerun is a wrapper: kill its whole group
print(f"total {time.time()-t0:.1f}s")
