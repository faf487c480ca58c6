"""Screenshots of the rerun viewer showing a replay, taken without a display.

    .venv/bin/python scripts/rerun_screenshots.py [--rrd FILE.rrd] [--at 4 15] [--out docs]

Without ``--rrd`` the sample recording is made (once, into the cache, as ``socialnav demo``
does) and replayed with ``socialnav replay --rerun`` into a temporary folder; its size is
printed. Then Xvfb and the viewer shipped in the rerun-sdk wheel (software Vulkan: Mesa's
lavapipe) are started, the viewer's time is set to each ``--at`` second after the first frame,
and ``OUT/rerun_<s>s.png`` is written (at most ``--width`` pixels wide). Every process it
starts is ended by its id.

Needs the Debian packages ``xvfb mesa-vulkan-drivers libvulkan1 libxkbcommon-x11-0
libxcursor1 libxrandr2 libxi6``.
"""

from __future__ import annotations

import argparse
import io
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

import numpy as np

T = TypeVar("T")

LVP_ICD = "/usr/share/vulkan/icd.d/lvp_icd.x86_64.json"
WINDOW = (1600, 1000)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _free_display() -> int:
    for n in range(99, 200):
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists():
            return n
    msg = "no free X display number in 99..199"
    raise RuntimeError(msg)


def _end(proc: subprocess.Popen, name: str) -> None:
    """End ``proc`` and the process group it leads (TERM, then KILL)."""
    if proc.poll() is not None:
        return
    for sig, wait in ((signal.SIGTERM, 10), (signal.SIGKILL, 10)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(wait)
            return
        except subprocess.TimeoutExpired:
            continue
    print(f"warning: {name} (pid {proc.pid}) did not end", file=sys.stderr)


@contextmanager
def _started(
    cmd: list[str], env: dict[str, str], name: str, log: Path
) -> Iterator[subprocess.Popen]:
    with open(log, "wb") as out:
        proc = subprocess.Popen(
            cmd, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )
    try:
        yield proc
    finally:
        _end(proc, name)


def replay_sample(tmp: Path) -> Path:
    """The sample replayed with ``socialnav replay --rerun``; the ``.rrd``'s path."""
    from socialnav.demo import sample_recording

    bag = sample_recording()
    rrd = tmp / "sample.rrd"
    cmd = [sys.executable, "-m", "socialnav", "replay", str(bag), "--out", str(tmp / "replay")]
    t0 = time.perf_counter()
    subprocess.run([*cmd, "--rerun", str(rrd), "--force"], check=True)
    print(f"{rrd}: {rrd.stat().st_size / 1e6:.1f} MB, replayed in {time.perf_counter() - t0:.0f} s")
    return rrd


def _wait_loaded(client, rrd: Path, timeout: float = 120.0):
    """The viewer's state once the recording's ``ros_time`` spans it all."""
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        state = _retry(client.get_state, "get_state")
        for rec in state.recordings:
            for tl in rec.timelines:
                if tl.name == "ros_time" and tl.start is not None and not state.loading:
                    if last is not None and tl.end == last:
                        return state, tl
                    last = tl.end
        time.sleep(1.0)
    msg = f"the viewer did not load {rrd} within {timeout:.0f} s"
    raise RuntimeError(msg)


def _park_pointer(display: int, xy: tuple[int, int]) -> None:
    """Move the X pointer (at the screen's centre: over a view, it shows hover tooltips)."""
    import ctypes
    import ctypes.util

    x11 = ctypes.cdll.LoadLibrary(ctypes.util.find_library("X11") or "libX11.so.6")
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XDefaultRootWindow.argtypes = [ctypes.c_void_p]
    x11.XDefaultRootWindow.restype = ctypes.c_ulong
    x11.XWarpPointer.argtypes = (
        [ctypes.c_void_p, ctypes.c_ulong, ctypes.c_ulong]
        + [ctypes.c_int] * 2
        + [ctypes.c_uint] * 2
        + [ctypes.c_int] * 2
    )
    x11.XFlush.argtypes = x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    dpy = x11.XOpenDisplay(f":{display}".encode())
    if not dpy:
        print(f"warning: cannot open display :{display} to move the pointer", file=sys.stderr)
        return
    x11.XWarpPointer(dpy, 0, x11.XDefaultRootWindow(dpy), 0, 0, 0, 0, *xy)
    x11.XFlush(dpy)
    x11.XCloseDisplay(dpy)


def _retry(call: Callable[[], T], what: str, tries: int = 4) -> T:
    """``call()``, again after a viewer timeout (a busy machine paints slowly)."""
    for k in range(tries):
        try:
            return call()
        except TimeoutError:
            if k == tries - 1:
                raise
            print(f"the viewer did not answer ({what}); again", file=sys.stderr)
    raise AssertionError  # unreachable


def _save_png(png: bytes, out: Path, width: int) -> int:
    """Write ``png`` scaled to ``width`` pixels wide, with an adaptive 256-colour palette."""
    from PIL import Image

    img = Image.open(io.BytesIO(png)).convert("RGB")
    if img.width > width:
        img = img.resize((width, round(img.height * width / img.width)), Image.LANCZOS)
    img = img.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    out.parent.mkdir(parents=True, exist_ok=True)
    img.save(out, optimize=True)
    return out.stat().st_size


def screenshots(rrd: Path, at: list[float], out_dir: Path, width: int, tmp: Path) -> list[Path]:
    """Start Xvfb and the viewer on ``rrd``; a screenshot ``at`` each second after its start."""
    from rerun.experimental import ViewerClient

    exe = Path(sys.executable).with_name("rerun")
    home = tmp / "home"
    home.mkdir(exist_ok=True)
    display = _free_display()
    env = {
        "HOME": str(home),
        "PATH": "/usr/bin:/bin",
        "DISPLAY": f":{display}",
        "WGPU_BACKEND": "vulkan",
        "VK_ICD_FILENAMES": LVP_ICD,
        "RERUN_ANALYTICS": "0",
    }
    subprocess.run([str(exe), "analytics", "disable"], env=env, check=False, capture_output=True)
    port = _free_port()
    written = []
    xvfb_cmd = ["Xvfb", f":{display}", "-screen", "0", f"{WINDOW[0]}x{WINDOW[1]}x24"]
    with _started([*xvfb_cmd, "-nolisten", "tcp"], env, "Xvfb", tmp / "xvfb.log") as xvfb:
        deadline = time.monotonic() + 20
        while not Path(f"/tmp/.X11-unix/X{display}").exists():
            if xvfb.poll() is not None or time.monotonic() > deadline:
                msg = f"Xvfb did not start: {(tmp / 'xvfb.log').read_text()[-2000:]}"
                raise RuntimeError(msg)
            time.sleep(0.1)
        viewer_cmd = [
            str(exe),
            "--renderer",
            "vulkan",
            "--window-size",
            f"{WINDOW[0]}x{WINDOW[1]}",
            "--port",
            str(port),
            "--hide-welcome-screen",
            str(rrd),
        ]
        with _started(viewer_cmd, env, "rerun viewer", tmp / "viewer.log") as viewer:
            client = None
            deadline = time.monotonic() + 60
            while client is None:
                if viewer.poll() is not None or time.monotonic() > deadline:
                    msg = f"the viewer did not start: {(tmp / 'viewer.log').read_text()[-2000:]}"
                    raise RuntimeError(msg)
                try:
                    client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
                    client.get_state()
                except Exception:
                    client = None
                    time.sleep(0.5)
            state, tl = _wait_loaded(client, rrd)
            _park_pointer(display, (WINDOW[0] * 3 // 4, 12))  # over the blank top bar
            for view in state.views:
                for rep in view.reports:
                    print(f"view {view.name!r}: {rep.severity}: {rep.summary} {rep.details or ''}")
            for s in at:
                stamp = np.datetime64(int(tl.start + s * 1e9), "ns")
                _retry(
                    lambda stamp=stamp: client.set_time(
                        "ros_time", timestamp=stamp, play_state="paused"
                    ),
                    "set_time",
                )
                time.sleep(2.0)  # let it fetch and paint that moment
                png = _retry(client.take_screenshot, "take_screenshot")
                out = out_dir / f"rerun_{s:g}s.png"
                size = _save_png(png, out, width)
                print(f"{out}: {size / 1e3:.0f} kB")
                written.append(out)
            for entry in client.get_logs():
                if entry.level in ("WARN", "ERROR"):
                    print(f"viewer {entry.level}: {entry.message}")
    return written


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rrd", type=Path, help="a recording to show (default: replay the sample)")
    ap.add_argument("--at", type=float, nargs="+", default=[4.0, 15.0], help="seconds in")
    ap.add_argument("--out", type=Path, default=Path("docs"), help="folder for the PNGs")
    ap.add_argument("--width", type=int, default=1280, help="largest PNG width [px]")
    ap.add_argument("--keep", type=Path, help="copy the replayed .rrd here")
    args = ap.parse_args()
    # on SIGTERM too: unwind, so that the viewer and Xvfb are ended and the folder removed
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    if shutil.which("Xvfb") is None or not Path(LVP_ICD).is_file():
        sys.exit(
            "needs Xvfb and software Vulkan: apt-get install xvfb mesa-vulkan-drivers libvulkan1 "
            "libxkbcommon-x11-0 libxcursor1 libxrandr2 libxi6"
        )
    with tempfile.TemporaryDirectory(prefix="rerun-shots-") as d:
        tmp = Path(d)
        rrd = args.rrd or replay_sample(tmp)
        if args.keep is not None and args.rrd is None:
            shutil.copy(rrd, args.keep)
        screenshots(rrd, args.at, args.out, args.width, tmp)


if __name__ == "__main__":
    main()
