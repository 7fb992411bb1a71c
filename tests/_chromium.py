"""A minimal headless-Chromium driver for tests: the DevTools protocol over a pipe.

Chromium's ``--remote-debugging-pipe`` reads protocol commands from file descriptor 3 and
writes replies and events to 4, each message a JSON object ended by a NUL byte: no port, no
websocket, no dependency beyond the standard library (Debian's ``chromium`` package).
"""

from __future__ import annotations

import json
import os
import select
import shutil
import subprocess
import tempfile
import time
from typing import Any

CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def find_chromium() -> str | None:
    for name in CANDIDATES:
        path = shutil.which(name)
        if path:
            return path
    return None


class ChromiumError(RuntimeError):
    pass


class Chromium:
    """One headless browser; `open(url)` gives a page session to `eval` JavaScript in."""

    def __init__(self, exe: str | None = None, *, timeout_s: float = 60.0) -> None:
        exe = exe or find_chromium()
        if exe is None:
            raise ChromiumError("no chromium executable on PATH")
        self.timeout_s = timeout_s
        self.profile = tempfile.mkdtemp(prefix="monopod-chromium-")
        r_cmd, w_cmd = os.pipe()  # we write commands, chromium reads fd 3
        r_ev, w_ev = os.pipe()  # chromium writes fd 4, we read

        def child_fds() -> None:
            a, b = os.dup(r_cmd), os.dup(w_ev)
            os.dup2(a, 3)
            os.dup2(b, 4)
            os.set_inheritable(3, True)
            os.set_inheritable(4, True)

        args = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--remote-debugging-pipe",
                f"--user-data-dir={self.profile}", "--no-first-run", "--no-default-browser-check",
                "--disable-extensions", "--disable-background-networking",
                "--disable-dev-shm-usage", "--mute-audio", "--window-size=1300,900",
                # a page nobody looks at still animates at full rate (no throttling)
                "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
                "--disable-backgrounding-occluded-windows",
                "about:blank"]
        # its log goes to a file: a pipe nobody reads would fill and stall the browser
        self._log = open(os.path.join(self.profile, "stderr.log"), "w+b")  # noqa: SIM115
        self.proc = subprocess.Popen(args, preexec_fn=child_fds, close_fds=False,
                                     stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=self._log)
        os.close(r_cmd)
        os.close(w_ev)
        self._w, self._r = w_cmd, r_ev
        self._buf = b""
        self._id = 0
        self.events: list[dict[str, Any]] = []

    # -- protocol -------------------------------------------------------------------------
    def _read_message(self, deadline: float) -> dict[str, Any]:
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise ChromiumError("no answer from chromium in time")
            ready, _, _ = select.select([self._r], [], [], left)
            if not ready:
                continue
            chunk = os.read(self._r, 1 << 16)
            if not chunk:
                self._log.seek(0)
                err = self._log.read().decode(errors="replace")
                raise ChromiumError(f"chromium closed the pipe: {err[-800:]}")
            self._buf += chunk
        raw, self._buf = self._buf.split(b"\0", 1)
        return json.loads(raw)

    def call(self, method: str, params: dict | None = None, session: str | None = None
             ) -> dict[str, Any]:
        self._id += 1
        msg: dict[str, Any] = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + self.timeout_s
        while True:
            m = self._read_message(deadline)
            if m.get("id") == self._id:
                if "error" in m:
                    raise ChromiumError(f"{method}: {m['error']}")
                return m.get("result", {})
            if "method" in m:
                self.events.append(m)

    # -- pages ----------------------------------------------------------------------------
    def open(self, url: str, *, load_timeout_s: float = 30.0) -> str:
        """Open `url` in a new page and wait until it has loaded; returns the session."""
        target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        sid = self.call("Target.attachToTarget", {"targetId": target, "flatten": True}
                        )["sessionId"]
        self.call("Runtime.enable", session=sid)
        self.call("Page.enable", session=sid)
        self.call("Page.navigate", {"url": url}, session=sid)
        deadline = time.monotonic() + load_timeout_s
        while self.eval(sid, "document.readyState") != "complete":
            if time.monotonic() > deadline:
                raise ChromiumError(f"{url} did not finish loading in {load_timeout_s} s")
            time.sleep(0.05)
        return sid

    def eval(self, session: str, expression: str) -> Any:
        """The value of a JavaScript expression in the page (JSON-able values)."""
        r = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                           "awaitPromise": True}, session=session)
        if "exceptionDetails" in r:
            raise ChromiumError(f"{expression[:80]}: {r['exceptionDetails']}")
        return r["result"].get("value")

    def exceptions(self) -> list[str]:
        """JavaScript exceptions the pages threw so far."""
        return [json.dumps(ev["params"].get("exceptionDetails", {}))[:500]
                for ev in self.events if ev.get("method") == "Runtime.exceptionThrown"]

    def screenshot(self, session: str, path: str, *, full_page: bool = True) -> None:
        import base64

        params: dict[str, Any] = {"format": "png"}
        if full_page:
            m = self.call("Page.getLayoutMetrics", session=session)["cssContentSize"]
            params.update(captureBeyondViewport=True, clip={
                "x": 0, "y": 0, "width": m["width"], "height": m["height"], "scale": 1})
        data = self.call("Page.captureScreenshot", params, session=session)["data"]
        with open(path, "wb") as f:
            f.write(base64.b64decode(data))

    def close(self) -> None:
        try:
            if self.proc.poll() is None:
                try:
                    self.call("Browser.close")
                except (ChromiumError, OSError):
                    pass
                try:
                    self.proc.wait(10)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait(10)
        finally:
            for fd in (self._w, self._r):
                try:
                    os.close(fd)
                except OSError:
                    pass
            self._log.close()
            shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self) -> Chromium:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
