#!/usr/bin/env python3
"""Screenshot of a VTI recording in Rerun's web viewer, for the README (docs/img/).

    python3 scripts/view_screenshot.py out/run/view.rrd docs/img/rerun-rut.png

Needs the rerun-sdk of the Rust SDK's version (0.36.3), playwright (pip) and a Chromium
(`apt-get install chromium`); the viewer renders on the CPU (SwiftShader), so give it time.
Not part of the tests: it makes a picture, it checks nothing.
"""

import argparse
import pathlib
import os
import shutil
import signal
import subprocess
import sys
import time
import urllib.parse


def blueprint(wheel: int):
    """The picture's layout: the scene large, beside the wheel's forces, its sinkage and the
    energy section, at the last tick (the whole rut)."""
    import rerun.blueprint as rrb

    w = f"/wheels/{wheel}"
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="/world", name="surface coloured by sinkage, wheel, contact forces"),
            rrb.Vertical(
                rrb.TimeSeriesView(name="spindle forces Fx, Fz (N)", contents=[f"{w}/Fx_N", f"{w}/Fz_N"]),
                rrb.TimeSeriesView(name="sinkage (m)", contents=[f"{w}/sinkage_m", f"{w}/peak_sinkage_m"]),
                rrb.TensorView(origin=f"/section/{wheel}", name="energy absorbed along the path (J/m³)"),
            ),
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline="tick", play_state="following"),
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("rrd", type=pathlib.Path, help="a recording written by vti run/serve --record")
    ap.add_argument("png", type=pathlib.Path, help="where the screenshot goes")
    ap.add_argument("--wait-s", type=float, default=60.0, help="time the viewer gets to load and draw")
    ap.add_argument("--size", default="1600x900", help="window size, WxH")
    ap.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    ap.add_argument("--wheel", type=int, default=0, help="the wheel whose plots are shown")
    a = ap.parse_args()
    if not a.rrd.is_file():
        sys.exit(f"{a.rrd}: no such recording")
    from playwright.sync_api import sync_playwright  # pip install playwright

    w, h = (int(v) for v in a.size.split("x"))
    # In its own process group: `python -m rerun` runs the viewer binary as a child, which a
    # plain terminate() would leave serving (and holding the ports) after the script.
    viewer = subprocess.Popen(
        [sys.executable, "-m", "rerun", "--serve-web", "--web-viewer-port", "9090", "--port", "9876", str(a.rrd)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    proxy = "rerun+http://127.0.0.1:9876/proxy"
    try:
        time.sleep(5)
        import rerun as rr
        from rerun.experimental import RrdReader

        # The layout, sent as a blueprint of the recording itself (its application and id).
        rec = RrdReader(str(a.rrd)).recordings()[0]
        rr.init(rec.application_id, recording_id=rec.recording_id)
        rr.connect_grpc(proxy)
        rr.send_blueprint(blueprint(a.wheel), make_active=True, make_default=True)
        rr.disconnect()
        url = "http://127.0.0.1:9090/?url=" + urllib.parse.quote(proxy, safe="")
        with sync_playwright() as p:
            browser = p.chromium.launch(
                executable_path=a.chromium,
                args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"],
            )
            page = browser.new_page(viewport={"width": w, "height": h})
            page.goto(url)
            page.wait_for_timeout(int(a.wait_s * 1000))
            a.png.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(a.png))
            browser.close()
    finally:
        os.killpg(viewer.pid, signal.SIGTERM)
        viewer.wait(timeout=10)
    print(f"{a.png}: {w}×{h}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
