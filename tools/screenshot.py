#!/usr/bin/env python3
"""Render a .rrd headless with the viewer binary of PyPI rerun-sdk and save a screenshot after
the views have settled (the viewer's own --screenshot-to fires on the first frames, before the
2D view has fitted its bounds).

usage: screenshot.py REC.rrd OUT.png [WxH] [settle_s]
needs: pip install rerun-sdk==0.36.3; a Vulkan driver (lavapipe: mesa-vulkan-drivers).
"""
import os
import subprocess
import sys
import time

import rerun_sdk.rerun_cli as _cli  # the wheel ships the viewer binary here
from rerun.experimental import ViewerClient

rrd, out = sys.argv[1], sys.argv[2]
size = sys.argv[3] if len(sys.argv) > 3 else "1600x900"
settle_s = float(sys.argv[4]) if len(sys.argv) > 4 else 12.0
viewer = os.environ.get("EGI_RERUN") or os.path.join(os.path.dirname(_cli.__file__), "rerun")
port = os.environ.get("EGI_RERUN_PORT", "9876")
env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR", "/tmp"))
p = subprocess.Popen([viewer, rrd, "--headless", "--window-size", size, "--port", port], env=env,
                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
try:
    client = None
    for _ in range(60):
        try:
            client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
            break
        except Exception:
            time.sleep(0.5)
    if client is None:
        sys.exit("could not connect to the headless viewer")
    time.sleep(settle_s)
    client.save_screenshot(os.path.abspath(out))
    time.sleep(1.0)
finally:
    p.terminate()
    p.wait(timeout=20)
print(out)
