"""Screenshots of a saved Meshcat page with headless Chromium.

Debian's ``chromium`` renders the page offline (the static HTML carries
meshcat's JavaScript inline) with WebGL on its software rasteriser, so this
works on a machine without a display or GPU.  The test suite uses it to check
that the animation draws the scene, and ``make figures`` to picture it in the
README.

Chromium is driven over its DevTools protocol on a pipe
(``--remote-debugging-pipe``: commands in on fd 3, replies out on fd 4, one
JSON message per NUL-terminated chunk), so the screenshot is taken when the
page says the scene is there, not after a guessed delay: a script polls
meshcat's scene tree until it holds the expected number of meshes (and the
recording, if one is to be shown at a given time), seeks the animation, lets
two frames render, and only then is ``Page.captureScreenshot`` called.
(Chromium's own ``--screenshot`` with ``--virtual-time-budget`` hangs on about
one page load in three here.)
"""

import base64
import fcntl
import json
import os
import select
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
DEFAULT_WINDOW_SIZE = (1280, 800)
# The script that waits for the scene.  It resolves with the number of meshes
# drawn under /drake, or rejects after the timeout.
_WAIT_FOR_SCENE_JS = """
new Promise((resolve, reject) => {
  const minMeshes = %(min_meshes)d, seekTime = %(seek)s, timeoutMs = %(timeout_ms)d;
  const showControls = %(show_controls)s;
  const start = performance.now();
  const meshes = () => {
    const drake = window.viewer && window.viewer.scene_tree.children["drake"];
    let count = 0;
    if (drake) drake.object.traverse((o) => { if (o.isMesh) count += 1; });
    return count;
  };
  const check = () => {
    const viewer = window.viewer;
    const count = meshes();
    const animated = seekTime === null || (viewer && viewer.animator.actions.length > 0);
    if (viewer && count >= minMeshes && animated) {
      if (seekTime !== null) { viewer.animator.pause(); viewer.animator.seek(seekTime); }
      // meshcat's control panel (dat.GUI, "Open Controls"), unless asked for.
      if (!showControls) {
        document.querySelectorAll(".dg.main").forEach((panel) => { panel.style.display = "none"; });
      }
      viewer.set_dirty();
      requestAnimationFrame(() => requestAnimationFrame(() => resolve(count)));
    } else if (performance.now() - start > timeoutMs) {
      reject(new Error(`scene not drawn: ${count} of ${minMeshes} meshes, animated ${animated}`));
    } else {
      setTimeout(check, 50);
    }
  };
  check();
})
"""


class ScreenshotError(RuntimeError):
    """Chromium is missing, or it did not draw the scene or take the picture."""


def find_chromium() -> str:
    """Returns the path of a Chromium executable, or None if there is none."""
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


class _DevToolsPipe:
    """Chromium's DevTools protocol over --remote-debugging-pipe."""

    def __init__(self, command: list, deadline: float, log_path: Path):
        self._deadline = deadline
        # Chromium's chatter goes to a file: a pipe nobody reads would fill
        # up and stall it.
        self._log_path = log_path
        to_browser_read, self._to_browser = os.pipe()
        self._from_browser, from_browser_write = os.pipe()
        # Chromium expects the pipe ends as fds 3 and 4.  bash puts them
        # there (preexec_fn is unsafe with threads); duplicate them above 9
        # first so the redirections cannot clobber each other.
        high_read = fcntl.fcntl(to_browser_read, fcntl.F_DUPFD, 10)
        high_write = fcntl.fcntl(from_browser_write, fcntl.F_DUPFD, 10)
        for fd in (to_browser_read, from_browser_write):
            os.close(fd)
        shell = f"exec {shlex.join(command)} 3<&{high_read} 4>&{high_write}"
        with open(log_path, "wb") as log:
            self.process = subprocess.Popen(
                ["bash", "-c", shell],
                pass_fds=(high_read, high_write),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=log,
            )
        os.close(high_read)
        os.close(high_write)
        self._buffer = b""
        self._next_id = 0
        self._events = []

    def call(self, method: str, params: dict = None, session_id: str = None) -> dict:
        """Sends one command and returns its result (events are kept for wait_for)."""
        self._next_id += 1
        message = {"id": self._next_id, "method": method, "params": params or {}}
        if session_id is not None:
            message["sessionId"] = session_id
        try:
            os.write(self._to_browser, json.dumps(message).encode() + b"\0")
        except OSError:
            raise ScreenshotError(f"chromium exited: {self.stderr_tail()}") from None
        while True:
            reply = self._read_message()
            if "method" in reply:
                self._events.append(reply)
            elif reply.get("id") == self._next_id:
                if "error" in reply:
                    raise ScreenshotError(f"chromium: {method}: {reply['error'].get('message')}")
                return reply.get("result", {})

    def wait_for(self, event: str, session_id: str) -> dict:
        """Returns the first ``event`` of a session, waiting for it if need be."""
        while True:
            for index, message in enumerate(self._events):
                if message["method"] == event and message.get("sessionId") == session_id:
                    return self._events.pop(index)
            message = self._read_message()
            if "method" in message:
                self._events.append(message)

    def _read_message(self) -> dict:
        while b"\0" not in self._buffer:
            remaining = self._deadline - time.monotonic()
            if remaining <= 0:
                raise ScreenshotError("chromium did not answer in time")
            ready, _, _ = select.select([self._from_browser], [], [], remaining)
            if ready:
                chunk = os.read(self._from_browser, 1 << 20)
                if not chunk:
                    raise ScreenshotError(f"chromium exited: {self.stderr_tail()}")
                self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(message)

    def stderr_tail(self) -> str:
        lines = self._log_path.read_bytes().decode(errors="replace").strip().splitlines()
        return " ".join(line for line in lines[-3:] if "dbus" not in line)

    def close(self) -> None:
        if self.process.poll() is None:
            try:
                os.write(
                    self._to_browser,
                    json.dumps({"id": 0, "method": "Browser.close"}).encode() + b"\0",
                )
                self.process.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                self.process.kill()
                self.process.wait()
        for fd in (self._to_browser, self._from_browser):
            os.close(fd)


def screenshot_html(
    html_path: Path,
    png_path: Path,
    *,
    window_size: tuple = DEFAULT_WINDOW_SIZE,
    min_meshes: int = 1,
    animation_time_s: float = None,
    show_controls: bool = False,
    timeout_s: float = 120.0,
) -> Path:
    """Opens a saved Meshcat page in headless Chromium and saves a PNG of it.

    Chromium runs with a fresh, empty profile, no sandbox (the tests run as
    root), no network services and software WebGL.  The picture is taken
    once the page's scene tree holds ``min_meshes`` meshes under ``/drake``
    and, with ``animation_time_s``, once its recording is loaded and paused
    at that time.

    Args:
        html_path: the page (Meshcat.StaticHtml) to open.
        png_path: where to write the screenshot.
        window_size: (width, height) of the page's viewport and of the PNG.
        min_meshes: meshes the scene must hold first (0 for an empty scene).
        animation_time_s: show the recording at this time; None leaves it
            playing from wherever it is when the scene is ready.
        show_controls: keep meshcat's control panel (its "Open Controls" bar
            in the top right corner) in the picture.
        timeout_s: wall-clock limit for the whole screenshot.

    Returns:
        png_path.

    Raises:
        ScreenshotError: no Chromium, the scene was not drawn in time, or
            Chromium failed.
    """
    chromium = find_chromium()
    if chromium is None:
        raise ScreenshotError("chromium is not installed (apt-get install chromium)")
    html_path, png_path = Path(html_path).resolve(), Path(png_path)
    if not html_path.is_file():
        raise ScreenshotError(f"{html_path}: no such page")
    deadline = time.monotonic() + timeout_s
    with tempfile.TemporaryDirectory(prefix="chromium-profile-") as profile:
        command = [
            chromium,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-unsafe-swiftshader",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-default-apps",
            "--hide-scrollbars",
            "--remote-debugging-pipe",
            f"--user-data-dir={profile}",
            f"--window-size={window_size[0]},{window_size[1]}",
            "about:blank",
        ]
        browser = _DevToolsPipe(command, deadline, Path(profile) / "chromium.log")
        try:
            session = _attach_to_page(browser, deadline)
            # Navigate from the blank page only now, so the script below runs
            # in the loaded page's context, not in one torn down under it.
            width, height = (int(v) for v in window_size)
            browser.call(
                "Emulation.setDeviceMetricsOverride",
                {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
                session,
            )
            browser.call("Page.enable", session_id=session)
            browser.call("Page.navigate", {"url": html_path.as_uri()}, session)
            browser.wait_for("Page.loadEventFired", session)
            wait_ms = int(1000 * max(deadline - time.monotonic() - 5.0, 1.0))
            script = _WAIT_FOR_SCENE_JS % {
                "min_meshes": int(min_meshes),
                "seek": "null" if animation_time_s is None else repr(float(animation_time_s)),
                "show_controls": "true" if show_controls else "false",
                "timeout_ms": wait_ms,
            }
            result = browser.call(
                "Runtime.evaluate",
                {"expression": script, "awaitPromise": True, "returnByValue": True},
                session,
            )
            if "exceptionDetails" in result:
                details = result["exceptionDetails"]
                text = details.get("exception", {}).get("description") or details.get("text")
                raise ScreenshotError(f"{html_path}: {text.splitlines()[0]}")
            shot = browser.call("Page.captureScreenshot", {"format": "png"}, session)
        finally:
            browser.close()
    png_path.write_bytes(base64.b64decode(shot["data"]))
    return png_path


def _attach_to_page(browser: _DevToolsPipe, deadline: float) -> str:
    """Attaches to the browser's page target; returns the session id."""
    while True:
        targets = browser.call("Target.getTargets")["targetInfos"]
        pages = [target for target in targets if target["type"] == "page"]
        if pages:
            attached = browser.call(
                "Target.attachToTarget", {"targetId": pages[0]["targetId"], "flatten": True}
            )
            return attached["sessionId"]
        if time.monotonic() > deadline:
            raise ScreenshotError("chromium opened no page")
        time.sleep(0.05)


def filmstrip(
    html_path: Path,
    png_path: Path,
    times_s: list,
    *,
    columns: int = 2,
    frame_size: tuple = (640, 400),
    min_meshes: int = 1,
) -> Path:
    """Screenshots a recording at several times and tiles them, labelled, in one PNG.

    Each frame is shot at DEFAULT_WINDOW_SIZE and scaled to ``frame_size``.

    Args:
        html_path: a page with a recording (e.g. an ``--animation`` file).
        png_path: where to write the tiled picture.
        times_s: the recording times to show, in reading order.
        columns: frames per row.
        frame_size: (width, height) of each tile.
        min_meshes: as for screenshot_html.

    Returns:
        png_path.
    """
    from PIL import Image, ImageDraw

    rows = -(-len(times_s) // columns)
    sheet = Image.new("RGB", (columns * frame_size[0], rows * frame_size[1]), "white")
    with tempfile.TemporaryDirectory(prefix="filmstrip-") as folder:
        for index, time_s in enumerate(times_s):
            shot = Path(folder) / f"{index}.png"
            screenshot_html(html_path, shot, min_meshes=min_meshes, animation_time_s=time_s)
            with Image.open(shot) as image:
                tile = image.convert("RGB").resize(frame_size, Image.LANCZOS)
            draw = ImageDraw.Draw(tile)
            label = f"t = {time_s:g} s"
            left, top, right, bottom = draw.textbbox((12, frame_size[1] - 26), label)
            draw.rectangle((left - 6, top - 4, right + 6, bottom + 4), fill="white")
            draw.text((12, frame_size[1] - 26), label, fill=(20, 20, 20))
            sheet.paste(
                tile, ((index % columns) * frame_size[0], (index // columns) * frame_size[1])
            )
    sheet.save(png_path)
    return Path(png_path)


def main(argv=None) -> int:
    """``python -m tools.screenshot PAGE.html SHOT.png [--time SECONDS ...]``."""
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m tools.screenshot",
        description=(
            "Screenshot a saved Meshcat page (e.g. an --animation file) with headless "
            "Chromium; several --time options tile those instants of its recording."
        ),
    )
    parser.add_argument("page", type=Path, help="the HTML page")
    parser.add_argument("png", type=Path, help="the PNG to write")
    parser.add_argument(
        "--time",
        type=float,
        action="append",
        metavar="SECONDS",
        help="show the recording at this time (repeat for a tiled strip of instants)",
    )
    args = parser.parse_args(argv)
    try:
        if args.time and len(args.time) > 1:
            filmstrip(args.page, args.png, args.time)
        else:
            time_s = args.time[0] if args.time else None
            screenshot_html(args.page, args.png, animation_time_s=time_s)
    except ScreenshotError as error:
        print(f"screenshot: error: {error}", file=sys.stderr)
        return 2
    print(f"wrote {args.png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
