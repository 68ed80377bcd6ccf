#!/usr/bin/env python3
"""Opens a saved rigscope view (.rrd) in Rerun's own web viewer under
headless Chromium and checks what a user without a GPU would meet:

- the chunk count (`rerun rrd stats`) is under --max-chunks;
- the .rrd is at most --max-ratio times the recording it came from (--mcap);
- the web viewer has the whole recording (the `time` timeline reaches
  --duration-s) within --max-load-s of the page being opened.

The viewer is served by `rerun --serve-web FILE.rrd` (web viewer over
HTTP, the file over gRPC); Chromium is driven over the DevTools protocol
(`websockets` from PyPI): the viewer's own WebHandle (caught as the page starts it) tells the time
range it has loaded. The clock starts when the page is opened, so the
viewer's own start-up counts; --baseline measures that start-up alone
(an almost empty .rrd over the same range, opened the same way first)
and reports this file's share over it. Each figure is printed with the
load average. Screenshots go to --screens: up to three while loading,
one when loaded (the baseline's in --screens/baseline). --blueprint
FILE.rbl is served with the view and replaces its layout (to look at
views the default layout keeps in a tab: the viewer draws on a canvas,
so a tab cannot be clicked by name).

Exit 0: all targets met; 1: a target missed (says which); 2: the check
could not run (says why).
"""

import argparse
import asyncio
import base64
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request

import websockets


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_http(url, timeout_s):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            with urllib.request.urlopen(url, timeout=1) as r:
                return r.read()
        except OSError:
            time.sleep(0.2)
    raise RuntimeError(f"{url} did not answer within {timeout_s} s")


def start_group(cmd):
    """Start `cmd` in a process group of its own: `rerun` from PyPI is a
    Python wrapper that runs the real viewer binary as a child, and
    stopping the wrapper alone left that child serving (and taking CPU)
    after the check had finished."""
    return subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def stop_group(proc):
    """Stop `proc` and every process it started."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(10)
            # The group may outlive its leader: make sure it is gone.
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            return
        except subprocess.TimeoutExpired:
            pass
        time.sleep(0.5)


def start_chromium(binary, width, extra_flags=()):
    """Headless Chromium in a process group of its own (see `start_group`)
    with a fresh profile, open on about:blank: returns the process, the
    profile directory (the caller removes both, `stop_group` and rmtree)
    and the page's DevTools websocket URL."""
    debug_port = free_port()
    profile = tempfile.mkdtemp(prefix="rigscope-chromium-")
    chrome = start_group(
        [
            binary,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            *extra_flags,
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={profile}",
            f"--remote-debugging-port={debug_port}",
            f"--window-size={width},1000",
            "about:blank",
        ]
    )
    try:
        wait_http(f"http://127.0.0.1:{debug_port}/json/version", 30)
        targets = json.loads(wait_http(f"http://127.0.0.1:{debug_port}/json/list", 10))
        page_ws = next(t for t in targets if t["type"] == "page")["webSocketDebuggerUrl"]
    except BaseException:
        stop_group(chrome)
        shutil.rmtree(profile, ignore_errors=True)
        raise
    return chrome, profile, page_ws


def chunk_count(rerun, rrd):
    out = subprocess.run(
        [rerun, "rrd", "stats", rrd], capture_output=True, text=True, check=True
    ).stdout
    # Digits are grouped with thin spaces: "19\u2009124".
    m = re.search("^num_chunks = ([0-9 \u2009\u202f\u00a0]+)$", out, re.M)
    if not m:
        raise RuntimeError("no num_chunks in `rerun rrd stats` output")
    return int(re.sub("[^0-9]", "", m.group(1)))


class Page:
    def __init__(self, ws):
        self.ws = ws
        self.next_id = 0

    async def call(self, method, **params):
        self.next_id += 1
        my_id = self.next_id
        await self.ws.send(json.dumps({"id": my_id, "method": method, "params": params}))
        while True:
            msg = json.loads(await self.ws.recv())
            if msg.get("id") == my_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})

    async def js(self, expr):
        r = await self.call("Runtime.evaluate", expression=expr, returnByValue=True)
        return r.get("result", {}).get("value")

    async def screenshot(self, path):
        r = await self.call("Page.captureScreenshot", format="png")
        with open(path, "wb") as f:
            f.write(base64.b64decode(r["data"]))
        print(f"view_check: screenshot {path}")


# The viewer's index.html keeps its WebHandle in a local (its
# `window._handle` is the value `start()` resolves to: undefined), so the
# handle is caught as it starts.
HOOK_JS = """
const __rigscope_hook = setInterval(() => {
  try {
    if (wasm_bindgen && wasm_bindgen.WebHandle && !wasm_bindgen.WebHandle.prototype.__hooked) {
      const proto = wasm_bindgen.WebHandle.prototype;
      const start = proto.start;
      proto.start = function (canvas) { window.__rigscope_handle = this; return start.call(this, canvas); };
      proto.__hooked = true;
      clearInterval(__rigscope_hook);
    }
  } catch (e) {}
}, 5);"""

# The loaded time range of the `time` timeline ({min, max} in ns), or null.
RANGE_JS = """(() => {
  const h = window.__rigscope_handle;
  if (!h) return null;
  try {
    const rid = h.get_active_recording_id();
    if (!rid) return null;
    const r = h.get_timeline_time_range(rid, "time");
    if (!r) return null;
    return JSON.stringify(r);
  } catch (e) { return "error: " + e; }
})()"""


def range_end_s(value):
    """The end of a time range the handle returned (ns on a duration timeline)."""
    if not value or value.startswith("error"):
        return None
    r = json.loads(value)
    end = r.get("max") if isinstance(r, dict) else r[1]
    return float(end) / 1e9


async def drive(args, url, screens):
    chrome, profile, page_ws = start_chromium(
        args.chromium, 1600, ["--disable-quic", "--enable-unsafe-swiftshader"]
    )
    try:
        async with websockets.connect(page_ws, max_size=64 << 20) as ws:
            page = Page(ws)
            await page.call("Page.enable")
            await page.call("Runtime.enable")
            await page.call("Page.addScriptToEvaluateOnNewDocument", source=HOOK_JS)
            start = time.monotonic()
            await page.call("Page.navigate", url=url)
            shots = 0
            loaded_at = None
            last = None
            first_at = None
            next_shot = start + 2.0
            while time.monotonic() - start < args.give_up_s:
                end = range_end_s(await page.js(RANGE_JS))
                now = time.monotonic()
                if end is not None and first_at is None:
                    first_at = now - start
                    print(f"view_check: {first_at:6.1f} s: viewer up, first data")
                if end is not None and end != last:
                    print(f"view_check: {now - start:6.1f} s: loaded up to {end:.2f} s")
                    last = end
                if end is not None and end >= args.duration_s - 0.05:
                    loaded_at = now - start
                    break
                if now >= next_shot and shots < 3:
                    await page.screenshot(os.path.join(screens, f"loading-{shots + 1}.png"))
                    shots += 1
                    next_shot = now + 5.0
                await asyncio.sleep(0.25)
            # Let the last frames draw, then look at the end of the data.
            await asyncio.sleep(3.0)
            await page.screenshot(os.path.join(screens, "loaded.png"))
            return first_at, loaded_at
    finally:
        stop_group(chrome)
        shutil.rmtree(profile, ignore_errors=True)


def loadavg():
    with open("/proc/loadavg") as f:
        return "load average " + " ".join(f.read().split()[:3])


def write_almost_empty(path, duration_s):
    """One scalar at 0 and at `duration_s` on `time`: what the viewer
    needs to show a recording, and nothing more."""
    import rerun as rr

    rec = rr.RecordingStream("rigscope")
    rec.save(path)
    for t in (0.0, duration_s):
        rec.set_time("time", duration=t)
        rec.log("signals/x", rr.Scalars([0.0]))
    rec.flush()
    rec.disconnect()


def open_in_viewer(args, rrd, screens):
    """Serve `rrd` with `rerun --serve-web`, open it in Chromium:
    (first data at, whole range loaded at) in s, or None when it could
    not run."""
    os.makedirs(screens, exist_ok=True)
    web_port, grpc_port = free_port(), free_port()
    server = start_group(
        [
            args.rerun,
            "--serve-web",
            "--web-viewer-port",
            str(web_port),
            "--port",
            str(grpc_port),
            rrd,
        ]
        + ([args.blueprint] if args.blueprint and rrd == args.rrd else [])
    )
    try:
        wait_http(f"http://127.0.0.1:{web_port}/", 30)
        url = (
            f"http://127.0.0.1:{web_port}/?renderer=webgl&url="
            f"rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc_port}%2Fproxy"
        )
        return asyncio.run(drive(args, url, screens))
    except RuntimeError as e:
        print(f"view_check: could not run: {e}")
        return None
    finally:
        stop_group(server)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rrd", required=True)
    p.add_argument("--mcap", help="the recording the view came from (size ratio)")
    p.add_argument("--rerun", default="rerun")
    p.add_argument("--chromium", default="chromium")
    p.add_argument("--screens", default="/tmp/rigscope-screens")
    p.add_argument("--duration-s", type=float, default=30.0)
    p.add_argument("--max-load-s", type=float, default=20.0)
    p.add_argument("--give-up-s", type=float, default=120.0)
    p.add_argument("--max-chunks", type=int, default=500)
    p.add_argument("--max-ratio", type=float, default=3.0)
    p.add_argument(
        "--soft-targets",
        action="store_true",
        help="report a missed size-ratio or load-time target without failing "
        "(issue 12 is open on both); the chunk count still fails",
    )
    p.add_argument(
        "--baseline",
        action="store_true",
        help="first open an almost empty .rrd the same way and report the "
        "viewer's own start-up, and this file's share over it",
    )
    p.add_argument(
        "--blueprint",
        metavar="FILE.rbl",
        help="a blueprint (application id rigscope) to open the view with",
    )
    args = p.parse_args()
    os.makedirs(args.screens, exist_ok=True)
    failures = []
    soft = []

    chunks = chunk_count(args.rerun, args.rrd)
    rrd_bytes = os.path.getsize(args.rrd)
    print(f"view_check: {args.rrd}: {rrd_bytes} bytes, {chunks} chunks (target < {args.max_chunks})")
    if chunks >= args.max_chunks:
        failures.append(f"{chunks} chunks, target under {args.max_chunks}")
    if args.mcap:
        mcap_bytes = os.path.getsize(args.mcap)
        ratio = rrd_bytes / mcap_bytes
        print(f"view_check: {ratio:.2f} times its MCAP ({mcap_bytes} bytes; target <= {args.max_ratio})")
        if ratio > args.max_ratio:
            soft.append(f".rrd {ratio:.2f} times its MCAP, target {args.max_ratio}")

    if args.baseline:
        # The viewer's own start-up, measured the same way just before: an
        # almost empty .rrd over the same `time` range. What remains of
        # the load time is this file's (transfer, decode, first draws).
        with tempfile.TemporaryDirectory(prefix="rigscope-baseline-") as tmp:
            empty = os.path.join(tmp, "empty.rrd")
            write_almost_empty(empty, args.duration_s)
            base = open_in_viewer(args, empty, os.path.join(args.screens, "baseline"))
        if base is None:
            return 2
        print(f"view_check: {loadavg()}: viewer start-up (an almost empty .rrd): {base[1]:.1f} s")
    timing = open_in_viewer(args, args.rrd, args.screens)
    if timing is None:
        return 2
    first_at, loaded_at = timing
    if loaded_at is None:
        soft.append(f"not loaded completely within {args.give_up_s} s")
    else:
        print(
            f"view_check: {loadavg()}: whole recording loaded in {loaded_at:.1f} s "
            f"(first data at {first_at:.1f} s; target {args.max_load_s} s)"
        )
        if loaded_at > args.max_load_s:
            soft.append(f"loaded in {loaded_at:.1f} s, target {args.max_load_s} s")
        if args.baseline and base[1] is not None:
            print(
                f"view_check: this .rrd's own share: {loaded_at - base[1]:.1f} s "
                f"over the viewer's start-up"
            )
    if soft and args.soft_targets:
        print("view_check: TARGETS MISSED (reported, not failed): " + "; ".join(soft))
    else:
        failures.extend(soft)
    if failures:
        print("view_check: FAILED: " + "; ".join(failures))
        return 1
    print("view_check: ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
