#!/usr/bin/env python3
"""The status page and /metrics of a live coordinator (README.md, "Status page and metrics").

Starts `lumenfarm coordinator --http 127.0.0.1:0` (any free port, read from its log) and two
workers on loopback, submits a job of a small image that runs for a fixed time (--time), and
while it runs:

  test_1_metrics         `promtool check metrics` accepts /metrics, and
                         lumenfarm_iterations_summed_total grows between two scrapes;
  test_2_page_in_browser Debian's chromium, headless: the page's DOM after its script ran
                         lists both workers (ready) and the job with its preview <img>; two
                         screenshots taken a while apart differ, and so do two fetches of
                         /jobs/ID/preview.png; the screenshots are saved in
                         LUMENFARM_TEST_OUT (printed);
  test_3_final_preview   once the job is over, its preview is the PNG its client wrote;
  test_4_stops_on_sigint SIGINT ends the coordinator (130) and its HTTP server promptly.

Prints "SKIPPED: ..." and skips where chromium or promtool is not installed
(deploy/install-deps.sh installs both). Every wait is bounded; the settings below are
environment variables. Standard library only.

Run: python3 tests/http/test_status_page.py   (LUMENFARM_BIN overrides the binary)
"""

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest
import urllib.request

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.environ.get("LUMENFARM_BIN", os.path.join(ROOT, "build", "ci", "app", "lumenfarm"))
SCENE = os.path.join(ROOT, "scenes", "cornell-box.json")
OUT = os.environ.get("LUMENFARM_TEST_OUT") or tempfile.mkdtemp(prefix="lumenfarm-status-")
JOB_S = float(os.environ.get("LUMENFARM_TEST_JOB_S", "20"))  # the job's --time
START_S = float(os.environ.get("LUMENFARM_TEST_START_S", "15"))  # farm start-up limit
BROWSER_S = float(os.environ.get("LUMENFARM_TEST_BROWSER_S", "30"))  # one chromium run
CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium"
                                        if os.path.exists("/usr/bin/chromium") else None)
PROMTOOL = shutil.which("promtool")
WORKERS = ("page-w0", "page-w1")


def fetch(url, timeout=5):
    with urllib.request.urlopen(url, timeout=timeout) as r:
        return r.read()


def wait_for(what, predicate, limit_s):
    until = time.monotonic() + limit_s
    while time.monotonic() < until:
        value = predicate()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out after {limit_s} s waiting for {what}")


def chromium(args, url):
    """Runs headless chromium once (a fresh profile each time) and returns its stdout."""
    profile = tempfile.mkdtemp(prefix="lumenfarm-chromium-")
    try:
        cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
               "--no-first-run", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage",
               f"--user-data-dir={profile}", "--virtual-time-budget=2500"] + args + [url]
        r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           timeout=BROWSER_S, cwd=OUT)
        if r.returncode != 0:
            raise AssertionError(f"chromium exited {r.returncode}: {r.stderr[-2000:]!r}")
        return r.stdout.decode("utf-8", "replace")
    finally:
        shutil.rmtree(profile, ignore_errors=True)


class StatusPage(unittest.TestCase):
    procs = []

    @classmethod
    def start(cls, args, log):
        f = open(os.path.join(OUT, log), "w")
        p = subprocess.Popen([BIN] + args, stdout=f, stderr=subprocess.STDOUT,
                             start_new_session=True)
        cls.procs.append((p, f))
        return p

    @classmethod
    def log(cls, name):
        with open(os.path.join(OUT, name)) as f:
            return f.read()

    @classmethod
    def setUpClass(cls):
        os.makedirs(OUT, exist_ok=True)
        cls.start(["coordinator", "--bind", "tcp://127.0.0.1:*", "--http", "127.0.0.1:0",
                   "--flush-ms", "200", "--heartbeat-ms", "500"], "coordinator.log")
        def endpoints():
            text = cls.log("coordinator.log")
            zmq = re.search(r"listening on (tcp://127\.0\.0\.1:\d+)", text)
            http = re.search(r"status page on (http://127\.0\.0\.1:\d+/)", text)
            return (zmq.group(1), http.group(1)) if zmq and http else None
        endpoint, cls.url = wait_for("the coordinator's endpoints in its log", endpoints,
                                     START_S)
        for name in WORKERS:
            cls.start(["worker", "--connect", endpoint, "--name", name, "--threads", "1"],
                      name + ".log")
        cls.png = os.path.join(OUT, "submitted.png")
        cls.submit = cls.start(["submit", "--coordinator", endpoint, SCENE, "--width", "160",
                                "--height", "120", "--time", str(JOB_S), "--out", cls.png],
                               "submit.log")

        def running():
            s = cls.status()
            ready = [w for w in s.get("workers", []) if w.get("state") == "ready"]
            job = s.get("job")
            return job if len(ready) == 2 and job and job.get("iterations_done", 0) > 0 \
                and job.get("preview") else None
        cls.job = wait_for("two ready workers and a first preview", running, START_S)

    @classmethod
    def tearDownClass(cls):
        for p, f in reversed(cls.procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
            f.close()

    @classmethod
    def status(cls):
        try:
            return json.loads(fetch(cls.url + "api/status"))
        except (OSError, ValueError):
            return {}

    def summed(self, text):
        m = re.search(r"^lumenfarm_iterations_summed_total (\d+)$", text, re.M)
        self.assertIsNotNone(m, text)
        return int(m.group(1))

    def test_1_metrics(self):
        if not PROMTOOL:
            print("SKIPPED: promtool is not installed (Debian's prometheus package)")
            self.skipTest("promtool is not installed")
        first = fetch(self.url + "metrics").decode()
        r = subprocess.run([PROMTOOL, "check", "metrics"], input=first.encode(),
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=30)
        self.assertEqual(r.returncode, 0, r.stdout.decode() + "\n" + first)
        time.sleep(1.0)
        second = fetch(self.url + "metrics").decode()
        self.assertGreater(self.summed(second), self.summed(first))
        for name in WORKERS:
            self.assertRegex(second, rf'lumenfarm_worker_iterations_per_second\{{worker="{name}"\}} '
                             r"[0-9.e+]+\n")
        self.assertIn('lumenfarm_jobs{state="running"} 1\n', second)

    def test_2_page_in_browser(self):
        if not CHROMIUM:
            print("SKIPPED: chromium is not installed (Debian's chromium package)")
            self.skipTest("chromium is not installed")
        job = self.job["id"]
        dom = chromium(["--dump-dom"], self.url)
        rows = re.findall(r'<tr class="worker">(.*?)</tr>', dom)
        cells = [re.findall(r"<td>(.*?)</td>", row) for row in rows]
        self.assertEqual(sorted(c[0] for c in cells), sorted(WORKERS), dom)
        self.assertEqual([c[4] for c in cells], ["ready", "ready"], dom)
        self.assertIn(f'id="job-{job}"', dom)
        self.assertRegex(dom, rf'<img [^>]*src="/jobs/{job}/preview.png\?v=\d+"')
        shots = []
        previews = []
        for k in (1, 2):
            shot = os.path.join(OUT, f"status-page-{k}.png")
            if os.path.exists(shot):
                os.remove(shot)
            previews.append(fetch(self.url + f"jobs/{job}/preview.png"))
            chromium([f"--screenshot={shot}", "--window-size=900,700"], self.url)
            self.assertTrue(os.path.getsize(shot) > 1000, shot)
            print(f"screenshot {k}: {shot}")
            shots.append(shot)
            if k == 1:
                time.sleep(1.0)
        # Both screenshots show the job running (else raise LUMENFARM_TEST_JOB_S).
        self.assertEqual((self.status().get("job") or {}).get("id"), job,
                         "the job ended before the second screenshot")
        self.assertEqual(previews[0][:8], b"\x89PNG\r\n\x1a\n")
        self.assertNotEqual(previews[0], previews[1], "the preview did not change")
        with open(shots[0], "rb") as a, open(shots[1], "rb") as b:
            self.assertNotEqual(a.read(), b.read(), "the two screenshots are the same")

    def test_3_final_preview(self):
        job = self.job["id"]
        code = self.submit.wait(timeout=JOB_S + START_S)
        self.assertEqual(code, 0, self.log("submit.log"))
        with open(self.png, "rb") as f:
            written = f.read()
        status = wait_for("the finished job in the status",
                          lambda: [j for j in self.status().get("finished", [])
                                   if j["id"] == job], 5)
        self.assertEqual(status[0]["state"], "done")
        self.assertEqual(fetch(self.url + f"jobs/{job}/preview.png"), written)

    def test_4_stops_on_sigint(self):
        coordinator = self.procs[0][0]
        t0 = time.monotonic()
        os.killpg(coordinator.pid, signal.SIGINT)
        self.assertEqual(coordinator.wait(timeout=15), 130, self.log("coordinator.log"))
        self.assertLess(time.monotonic() - t0, 5)
        with self.assertRaises(OSError):  # the status page went with it
            fetch(self.url, timeout=2)


class HttpFlag(unittest.TestCase):
    """--http is checked before anything starts: exit 2 and a message naming the flag."""

    def refused(self, args, pattern):
        r = subprocess.run([BIN] + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           timeout=30)
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertRegex(r.stderr.decode(), pattern)

    def test_non_loopback_needs_public(self):
        self.refused(["coordinator", "--http", "0.0.0.0:8080"],
                     r"--http 0\.0\.0\.0:8080 is not a loopback address; add --public")

    def test_malformed_addresses(self):
        self.refused(["coordinator", "--http", "8080"], r"--http: '8080' is not HOST:PORT")
        self.refused(["coordinator", "--http", "127.0.0.1:70000"], r"PORT must be 0-65535")
        self.refused(["coordinator", "--http", "example.org:80"], r"HOST must be an IPv4")

    def test_not_with_in_process(self):
        self.refused(["render", SCENE, "--in-process", "--http", "127.0.0.1:0"],
                     r"--http serves the farm's status page: not with --in-process")


if __name__ == "__main__":
    if not os.path.exists(BIN):
        sys.exit(f"no lumenfarm binary at {BIN} (set LUMENFARM_BIN)")
    print(f"output folder: {OUT}")
    unittest.main(verbosity=2)
