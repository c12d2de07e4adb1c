"""`gac teleop --web`: the browser tuner, in Debian's headless Chromium against a real runtime, and its gatekeeping.

Chromium and ChromeDriver come from Debian (`apt-get install chromium chromium-driver`; `make test` installs them
when it runs as root); nothing here downloads a browser.
"""

import http.client
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np
import pytest

from conftest import ENV, start_hover_runtime, terminal_sigint
from gac_runtime.data.dataset import Dataset
from gac_runtime.transport import gain_protocol as GP
from gac_runtime.transport.gain_client import GainClient

websockets = pytest.importorskip("websockets", reason="the [web] extra (websockets) is not installed")
from websockets.sync.client import connect  # noqa: E402

pytestmark = pytest.mark.serial  # a browser against a live runtime, waits in wall-clock time: run alone, after the parallel pass (make test)

CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"

DOCS = Path(__file__).resolve().parents[1] / "docs"


@pytest.fixture
def tuner(tmp_path):
    """A runtime whose gain channel requires an HMAC key, and `gac teleop --web` bridging to it with that key."""
    key = tmp_path / "gain.key"
    key.write_text(os.urandom(32).hex() + "\n")  # as `openssl rand -hex 32 > key` writes it
    rt, port, rec = start_hover_runtime(tmp_path, "--hmac-key-file", str(key))
    web = subprocess.Popen([sys.executable, "-m", "gac_runtime", "--log-level", "warning", "teleop", "--web", "--port",
                            str(port), "--hmac-key-file", str(key), "--web-port", "0"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
                           preexec_fn=terminal_sigint)  # Ctrl-C ends it, whatever the test run was started from
    try:
        line = web.stdout.readline()
        assert line.startswith("gac teleop --web: open http://127.0.0.1:"), line + web.stderr.read()
        url = line.split("open ", 1)[1].strip()
        with GainClient("127.0.0.1", port, GP.load_key(str(key))) as watcher:  # an independent view of what is applied
            if watcher.join(10.0) is None:
                rt.send_signal(signal.SIGINT)
                raise AssertionError("no telemetry from the runtime in 10 s; its stderr:\n" + rt.communicate(timeout=20)[1])
            yield url, watcher, rec
    finally:
        for p in (web, rt):
            p.send_signal(signal.SIGINT)
        for name, p in (("gac teleop --web", web), ("the runtime", rt)):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:  # seen once (both tests of a fresh-clone run): say which one, for next time
                p.kill()
                warnings.warn(f"{name} did not end within 20 s of SIGINT; killed. stderr tail: {(p.communicate()[1] or '')[-2000:]}")


def watch(watcher: GainClient, pred, timeout=10.0) -> GP.Telemetry:
    end = time.monotonic() + timeout
    t = None
    while time.monotonic() < end:
        watcher.subscribe()  # renewed as a tuner does: the runtime drops a subscriber silent for 10 s
        t = watcher.telemetry(0.2) or t
        if t is not None and pred(t):
            return t
    raise AssertionError(f"runtime never reached the state; last telemetry: {t}")


def get(url: str, path: str, host: str | None = None):
    u = urlsplit(url)
    c = http.client.HTTPConnection(u.hostname, u.port, timeout=5)
    c.request("GET", path, headers={"Host": host} if host else {})
    r = c.getresponse()
    return r.status, dict(r.getheaders()), r.read().decode()


def test_only_this_machines_page_with_the_token_may_retune(tuner):
    url, watcher, _ = tuner
    u = urlsplit(url)
    token_q = "?" + u.query
    status, headers, body = get(url, "/" + token_q)
    assert status == 200 and headers["Content-Type"].startswith("text/html") and "gac teleop" in body
    assert headers["X-Frame-Options"] == "DENY" and "frame-ancestors 'none'" in headers["Content-Security-Policy"]
    status, _, body = get(url, "/")
    assert status == 403 and "token" in body
    status, _, body = get(url, "/?token=wrong")
    assert status == 403 and "token" in body
    # DNS rebinding: evil.example resolving to 127.0.0.1 reaches the port, but under its own Host name
    status, _, body = get(url, "/" + token_q, host=f"evil.example:{u.port}")
    assert status == 403 and "Host" in body
    assert get(url, "/admin" + token_q)[0] == 404
    ws = f"ws://{u.netloc}/ws"
    for origin, query in ((f"http://evil.example:{u.port}", token_q), (None, token_q), (f"http://{u.netloc}", "?token=x")):
        with pytest.raises(websockets.exceptions.InvalidStatus) as e:
            connect(ws + query, origin=origin, open_timeout=5).close()
        assert e.value.response.status_code == 403, (origin, query)
    with connect(ws + token_q, origin=f"http://{u.netloc}", open_timeout=5) as c:
        hello = json.loads(c.recv(5))
        assert hello["type"] == "hello" and [p["name"] for p in hello["presets"]] == ["free", "approach", "insert"]
        for bad in ("garbage", "[1, 2]", json.dumps({"type": "set", "k": [1, 2]}), json.dumps({"type": "set", "k": [-1] * 6}),
                    json.dumps({"type": "launch"}), json.dumps({"type": "preset", "index": "1"}),
                    # issue 24.13: these ended the socket with a traceback (1011), or were taken as gains
                    '{"type": "set", "k": [' + ", ".join(["1" + "0" * 400] * 6) + "]}", "[" * 2000 + "]" * 2000,
                    json.dumps({"type": "set", "k": [True] * 6})):
            c.send(bad)
            while (m := json.loads(c.recv(5)))["type"] != "error":
                pass
            assert "accepted" in m["message"] or "must be" in m["message"], (bad, m)
        c.send(json.dumps({"type": "launch"}))  # the socket is still open and served after all of them (a harmless ask)
        while (m := json.loads(c.recv(5)))["type"] != "error":
            pass
        assert "unknown type" in m["message"]
    t = watch(watcher, lambda t: True)
    assert t.source == "base" and t.counters["accepted"] == 0  # nothing of the above reached the runtime
    # two Host headers: a one-line 400, not a 500 with a traceback; a POST with the token does not serve the page
    c = http.client.HTTPConnection(u.hostname, u.port, timeout=5)
    c.putrequest("GET", "/" + token_q, skip_host=True)
    c.putheader("Host", u.netloc)
    c.putheader("Host", "evil.example")
    c.endheaders()
    r = c.getresponse()
    assert r.status == 400 and "Host" in r.read().decode()
    c = http.client.HTTPConnection(u.hostname, u.port, timeout=5)
    c.request("POST", "/" + token_q)
    r = c.getresponse()
    assert r.status == 405 and "gac teleop" not in r.read().decode()
    c = http.client.HTTPConnection(u.hostname, u.port, timeout=5)
    c.request("POST", "/" + token_q, body=b"x=1")  # a request body: the server's parser hangs up, no page either
    with pytest.raises((http.client.RemoteDisconnected, ConnectionResetError)):
        c.getresponse()


@pytest.mark.skipif(not (os.path.exists(CHROMIUM) and os.path.exists(CHROMEDRIVER)),
                    reason="Debian's chromium and chromium-driver are not installed (apt-get install chromium chromium-driver)")
def test_a_slider_moved_in_chromium_retunes_the_runtime(tuner, tmp_path):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import WebDriverWait

    url, watcher, rec = tuner
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
              "--disable-background-networking", "--disable-component-update", "--disable-sync",
              f"--user-data-dir={tmp_path / 'chromium'}", "--window-size=1400,760"):
        opts.add_argument(a)
    driver = webdriver.Chrome(options=opts, service=Service(executable_path=CHROMEDRIVER))
    try:
        wait = WebDriverWait(driver, 15)
        driver.get(url)
        wait.until(lambda d: d.execute_script("return window.gac.telemetry") > 5)
        # the sliders start at, and follow, the applied gains (issue 12: not at h(0)); read in one go, as the schedule moves them
        read = "const t = window.gac.state.telemetry; return [Number(document.getElementById('kp_z').value), t.kp[2], t.source]"
        end = time.monotonic() + 10.0  # the page sets its sliders from the telemetry it renders: on a loaded machine, later
        while True:
            shown, applied, source = driver.execute_script(read)
            if abs(shown - np.log10(applied)) < 0.0051 or time.monotonic() > end:
                break
            time.sleep(0.1)
        assert source == "base" and shown == pytest.approx(np.log10(applied), abs=0.0051)  # the slider's step: 0.01 decade
        # live plots at >= 20 Hz
        n0, t0 = driver.execute_script("return [window.gac.telemetry, performance.now()]")
        time.sleep(3.0)
        n1, t1 = driver.execute_script("return [window.gac.telemetry, performance.now()]")
        rate = (n1 - n0) / ((t1 - t0) / 1e3)
        assert rate >= 20.0, f"telemetry reached the page at {rate:.1f} Hz"
        # Hold freezes what the schedule applies now, so the step below starts from gains that stay put
        driver.find_element(By.ID, "hold").click()
        held = watch(watcher, lambda t: t.source == "hold" and not t.flags & GP.TelemetryFlags.LEASE)
        wait.until(lambda d: d.find_element(By.ID, "source").text == "hold")
        time.sleep(0.3)
        slider = driver.find_element(By.ID, "kp_z")
        v0 = float(slider.get_attribute("value"))
        assert v0 == pytest.approx(np.log10(held.kp[2]), abs=0.0051)
        # move K_p z up by 0.3 decades with the keyboard, as an operator does
        slider.send_keys(*[Keys.ARROW_RIGHT] * 30)
        v1 = float(slider.get_attribute("value"))
        assert v1 - v0 == pytest.approx(0.30, abs=1e-6)
        want = 10 ** v1
        t = watch(watcher, lambda t: t.source == "udp" and abs(t.kp[2] - want) < 0.01 * want)
        assert t.flags & GP.TelemetryFlags.LEASE  # a streaming tuner's gains are a lease
        np.testing.assert_allclose(t.kp[:2], held.kp[:2], rtol=0.012)  # the untouched sliders sent what was applied
        wait.until(lambda d: d.find_element(By.ID, "source").text == "udp")
        wait.until(lambda d: d.execute_script("return document.getElementById('flag_lease') !== null"))
        # a preset, then recording with a mark, from the page's buttons
        driver.find_element(By.ID, "preset_1").click()  # "approach"
        watch(watcher, lambda t: t.req_kp[2] == pytest.approx(10 ** (1.5 * -0.6 + 2.0), rel=1e-6))
        def click(element_id):  # and see the page send it
            n = driver.execute_script("return window.gac.sent")
            driver.find_element(By.ID, element_id).click()
            wait.until(lambda d: d.execute_script("return window.gac.sent") > n)

        click("record")
        watch(watcher, lambda t: t.flags & GP.TelemetryFlags.RECORDING)
        wait.until(lambda d: d.find_element(By.ID, "record").text == "Stop recording")
        time.sleep(0.3)
        click("success")
        time.sleep(0.2)
        assert driver.execute_script("return window.gac.state.recording") is True
        click("record")
        watch(watcher, lambda t: not t.flags & GP.TelemetryFlags.RECORDING)
        time.sleep(1.0)  # the plots fill their window for the picture
        shot = tmp_path / "webtuner.png"
        driver.save_screenshot(str(shot))
        assert shot.stat().st_size > 20_000
        if os.environ.get("GAC_SCREENSHOT_DOCS"):  # refresh the README's picture: GAC_SCREENSHOT_DOCS=1 pytest -k chromium
            shutil.copy(shot, DOCS / "webtuner.png")
        assert driver.execute_script("return window.gac.errors") == []
    finally:
        driver.quit()
    # the page closed: its lease is no longer renewed and the runtime falls back to the safe gains
    t = watch(watcher, lambda t: t.source == "safe")
    assert t.flags & GP.TelemetryFlags.TIMED_OUT
    (ep,) = list(Dataset(rec).episodes())
    assert ep.complete and ep.outcome["operator_mark"] is True and ep.outcome["gain_source"] == "udp"
