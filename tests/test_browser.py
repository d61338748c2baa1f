"""The HTML report in a real browser: headless Chromium driven over its DevTools protocol.

The page must load with no console error, every image must decode, every
internal link (``#anchor``) must have its target, and the verdict banner must
be on the first screen. Chromium is the Debian package ``chromium``
(``apt-get install -y chromium``); without it these tests fail, they do not
skip. The driver is ``websocket-client`` (test extra): one WebSocket to the
page's DevTools endpoint, no browser download, no WebDriver binary.
"""
from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

import pytest

import engines
from hmm_core import System
from validation.reporting.report import ReportContext, ScenarioRuns, spreading_interval, write_report

from conftest import DATA, PAPER
from figure_check import figure_problems

VIEWPORT = (1280, 800)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-extensions", "--disable-default-apps", "--mute-audio",
         "--disable-dev-shm-usage",
         "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0",
         f"--window-size={VIEWPORT[0]},{VIEWPORT[1]}"]

#: what the page is asked once it has loaded
_PROBE = """(() => {
  const imgs = [...document.images];
  const broken = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.alt || i.src.slice(0, 40));
  const links = [...document.querySelectorAll('a[href^="#"]')];
  const dead = links.filter(a => {
      const id = decodeURIComponent(a.getAttribute('href').slice(1));
      return !id || !document.getElementById(id);
  }).map(a => a.getAttribute('href'));
  const external = [...document.querySelectorAll('[src],[href]')]
      .map(e => e.getAttribute('src') || e.getAttribute('href'))
      .filter(u => u && !u.startsWith('#') && !u.startsWith('data:'));
  const sizes = imgs.map(i => ({natural: [i.naturalWidth, i.naturalHeight],
                                shown: [i.clientWidth, i.clientHeight]}));
  const b = document.querySelector('.banner');
  const r = b ? b.getBoundingClientRect() : null;
  return {images: imgs.length, broken, sizes, links: links.length, dead, external,
          banner: b ? {top: r.top, bottom: r.bottom, text: b.textContent} : null,
          innerHeight: window.innerHeight, scrollHeight: document.documentElement.scrollHeight};
})()"""


def chromium_path() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        p = shutil.which(name)
        if p:
            return p
    pytest.fail("Chromium is not installed: the browser test needs the Debian package "
                "'chromium' (apt-get install -y chromium); .ci/run installs it", pytrace=False)


class Page:
    """One Chromium page over the DevTools protocol (JSON messages on a WebSocket)."""

    def __init__(self, ws):
        self.ws, self.n, self.events = ws, 0, []

    def call(self, method, timeout=30.0, **params):
        self.n += 1
        self.ws.send(json.dumps({"id": self.n, "method": method, "params": params}))
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == self.n:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self.events.append(msg)
        raise TimeoutError(method)

    def wait_event(self, method, timeout=30.0):
        if any(e.get("method") == method for e in self.events):
            return
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msg = json.loads(self.ws.recv())
            self.events.append(msg)
            if msg.get("method") == method:
                return
        raise TimeoutError(method)

    def errors(self) -> list[str]:
        """Console errors, uncaught exceptions and browser log errors seen so far."""
        out = []
        for e in self.events:
            m, p = e.get("method"), e.get("params", {})
            if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                out.append("console: " + " ".join(str(a.get("value", a.get("description", "")))
                                                  for a in p.get("args", [])))
            elif m == "Runtime.exceptionThrown":
                d = p.get("exceptionDetails", {})
                out.append("exception: " + str(d.get("exception", {}).get("description")
                                               or d.get("text")))
            elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                out.append("log: " + p["entry"].get("text", ""))
        return out

    def evaluate(self, expr):
        r = self.call("Runtime.evaluate", expression=expr, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in r:
            raise RuntimeError(r["exceptionDetails"])
        return r["result"].get("value")

    def screenshot(self, path):
        data = self.call("Page.captureScreenshot", format="png")["data"]
        Path(path).write_bytes(base64.b64decode(data))


def _no_proxy_json(url):
    opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))
    with opener.open(url, timeout=5) as fh:
        return json.loads(fh.read())


def open_report(html_path, screenshot=None, scroll_to=None):
    """Load ``html_path`` in headless Chromium: the probe's answers, console errors, and
    (optionally) a screenshot of the first screen (or of the screen at ``#scroll_to``)."""
    import websocket  # websocket-client

    exe = chromium_path()
    profile = tempfile.mkdtemp(prefix="chromium-profile-")
    log = open(Path(profile).with_suffix(".log"), "w+b")     # never a full pipe
    proc = subprocess.Popen([exe, *FLAGS, f"--user-data-dir={profile}", "about:blank"],
                            stdout=subprocess.DEVNULL, stderr=log)
    try:
        port_file = Path(profile) / "DevToolsActivePort"
        end = time.monotonic() + 30
        while not (port_file.is_file() and port_file.read_text().strip()):
            if proc.poll() is not None:
                log.seek(0)
                raise RuntimeError("chromium exited: " + log.read().decode(errors="replace")[-2000:])
            if time.monotonic() > end:
                raise TimeoutError("chromium did not open its DevTools port in 30 s")
            time.sleep(0.05)
        port = int(port_file.read_text().split()[0])
        end = time.monotonic() + 10
        while True:
            pages = [t for t in _no_proxy_json(f"http://127.0.0.1:{port}/json/list")
                     if t.get("type") == "page"]
            if pages or time.monotonic() > end:
                break
            time.sleep(0.05)
        ws = websocket.create_connection(pages[0]["webSocketDebuggerUrl"], timeout=60,
                                         suppress_origin=True, http_no_proxy=["127.0.0.1"])
        try:
            page = Page(ws)
            for m in ("Page.enable", "Runtime.enable", "Log.enable"):
                page.call(m)
            page.call("Emulation.setDeviceMetricsOverride", width=VIEWPORT[0],
                      height=VIEWPORT[1], deviceScaleFactor=1, mobile=False)
            page.call("Page.navigate", url=Path(html_path).resolve().as_uri())
            page.wait_event("Page.loadEventFired", timeout=60)
            probe = page.evaluate(_PROBE)
            if screenshot is not None:
                if scroll_to:
                    page.evaluate(f"document.getElementById({json.dumps(scroll_to)})"
                                  ".scrollIntoView()")
                page.screenshot(screenshot)
            time.sleep(0.1)           # late console messages
            try:
                page.call("Runtime.evaluate", expression="1", timeout=5)
            except TimeoutError:
                pass
            return probe, page.errors()
        finally:
            ws.close()
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        shutil.rmtree(profile, ignore_errors=True)
        log.close()
        Path(log.name).unlink(missing_ok=True)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """A report with a passing scenario and a capsize that stops in every engine."""
    chromium_path()                               # fail at once when there is no browser
    out = tmp_path_factory.mktemp("browser")
    runs = []
    from hmm_core.problem.errors import SimulationError

    for scen in ("traj-static.toml", "capsize.toml"):
        s = System.from_files(PAPER, DATA / scen)
        r = ScenarioRuns(s.scenario.name, s.scenario.duration, source=str(DATA / scen),
                         spreading=spreading_interval(s.scenario))
        for e in ("hmm", "pinocchio"):
            try:
                r.frames[e] = engines.simulate(s, e)
                r.status[e] = "ok"
            except SimulationError as exc:
                r.frames[e] = exc.partial.to_frame()
                r.status[e] = "stopped"
                r.stops[e] = {"t": exc.time, "quantity": exc.quantity, "message": str(exc)}
        runs.append(r)
    ctx = ReportContext(argv=["validation/compare.py", "--engines", "hmm,pinocchio"],
                        model_path=str(PAPER), engines=["hmm", "pinocchio"])
    data = write_report(out, runs, context=ctx)
    return out, data


def test_report_in_chromium(report, tmp_path):
    out, data = report
    shot = tmp_path / "first-screen.png"
    t0 = time.perf_counter()
    probe, errors = open_report(out / "report.html", screenshot=shot)
    wall = time.perf_counter() - t0
    assert errors == [], errors
    assert probe["images"] == 4 and probe["broken"] == [], probe       # 2 scenarios × 2 figures
    assert probe["links"] >= 2 * len(data["scenarios"]) + 4 and probe["dead"] == [], probe
    assert probe["external"] == [], probe                                 # opens offline
    b = probe["banner"]
    assert b is not None and b["text"] == data["verdict"]
    assert 0 <= b["top"] and b["bottom"] <= probe["innerHeight"], probe   # first screen
    png = shot.read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    from PIL import Image

    with Image.open(shot) as im:
        assert im.size == VIEWPORT
    assert wall < 60


def test_the_browser_check_catches_what_it_is_for(report, tmp_path):
    """A broken image, a dead link and a console error in a copy of the report are each found."""
    out, _ = report
    html = (out / "report.html").read_text()
    bad = html.replace("</body>", "<a href='#no-such-section'>x</a>"
                       "<img alt='broken' src='data:image/png;base64,AAAA'>"
                       "<script>console.error('deliberate')</script></body>")
    page = tmp_path / "bad.html"
    page.write_text(bad)
    probe, errors = open_report(page)
    assert probe["dead"] == ["#no-such-section"]
    assert probe["broken"] == ["broken"]
    assert any("deliberate" in e for e in errors), errors


@pytest.fixture(scope="module")
def seven(tmp_path_factory):
    """A report of a short scenario (t_end = 0.5 s) on every engine that imports here (all
    seven where every backend is installed), its figures drawn in this process."""
    from validation.reporting import report as report_module

    chromium_path()
    out = tmp_path_factory.mktemp("seven")
    scen = out / "seven-short.toml"
    scen.write_text('name = "seven-short"\nt_end = 0.5\n[spreading]\nform = "sequential"\n'
                    'duration = 0.4\n[wind]\nbeaufort = 4\n')
    names = engines.available_engines()
    s = System.from_files(PAPER, scen)
    r = ScenarioRuns(s.scenario.name, s.scenario.duration, source=str(scen),
                     spreading=spreading_interval(s.scenario))
    for e in names:
        r.frames[e], r.status[e] = engines.simulate(s, e), "ok"
    report_module._CANVASES.clear()
    ctx = ReportContext(argv=["validation/compare.py", "--engines", ",".join(names)],
                        model_path=str(PAPER), engines=names)
    data = write_report(out, [r], context=ctx, jobs=1)
    canvases = dict(report_module._CANVASES)
    return out, names, data, canvases


@pytest.mark.slow
def test_seven_engines_figures_fit_and_read_at_page_width(seven, tmp_path):
    """Every engine of the legend inside its figure, no label in a neighbouring panel; in
    the browser the figures are shown at the page's text column (1140 CSS px at a 1280 px
    window) from PNGs of at least 1.2 pixels per CSS px, their aspect kept."""
    from validation.reporting import report as report_module

    out, names, data, canvases = seven
    assert len(names) >= 2, names
    assert {k[0] for k in canvases} == {"series", "diff"}
    for (kind, *_), (fig, _axes) in canvases.items():
        assert figure_problems(fig) == [], kind
        texts = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
        assert all(any(e in t for t in texts) for e in names[1:]), (kind, texts)
    shot = tmp_path / "seven.png"
    probe, errors = open_report(out / "report.html", screenshot=shot,
                                scroll_to="fig-seven-short-diff")
    assert errors == [] and probe["broken"] == [], (errors, probe)
    assert probe["images"] == 2, probe
    for im in probe["sizes"]:
        (nw, nh), (w, h) = im["natural"], im["shown"]
        assert w == report_module.DISPLAY_WIDTH, im
        assert nw >= 1.2 * w, im
        assert abs(h / w - nh / nw) < 0.01, im
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
