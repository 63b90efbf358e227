#!/usr/bin/env python3
"""`submit --client-id`: a new submit process with the same id gets its job back from a
coordinator resumed from its checkpoint (what a requeued Slurm batch script and a retried
Kubernetes Job pod do), and the image is bit-identical to an uninterrupted render. Without
Slurm and as any user: the same thing the Slurm test's requeue case needs (test_slurm.sh).

One coordinator (--checkpoint), one worker, one submit on a Unix socket in a temporary
folder; mid-job the coordinator gets SIGTERM (it writes its checkpoint and exits 143) and the
submit SIGTERM; then a new coordinator and a new submit with the same --client-id: the
coordinator must report the resumed job to it (no second job), and the report's
iterations_from_checkpoint must be > 0. With a different --client-id the resumed job is not
its job: the coordinator starts a second one (the check can fail).
  LUMENFARM_BIN=build/ci/app/lumenfarm python3 tests/deploy/test_client_id.py
"""
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
SCENE = os.path.join(REPO, "tests", "scenes", "mixed.json")
RENDER = ["--width", "64", "--height", "48", "--seed", "3", "--iterations", "800",
          "--no-progress"]
FARM = ["--heartbeat-ms", "200", "--flush-ms", "200", "--lease-ms", "3000"]
TIMEOUT_S = float(os.environ.get("CLIENT_ID_TEST_TIMEOUT_S", "60"))


def binary():
    b = os.environ.get("LUMENFARM_BIN") or os.path.join(REPO, "build", "ci", "app", "lumenfarm")
    if not os.path.exists(b):
        sys.exit("set LUMENFARM_BIN to the lumenfarm binary")
    return os.path.abspath(b)


class ClientId(unittest.TestCase):
    def setUp(self):
        self.bin = binary()
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = self.tmp.name
        self.addr = "ipc://" + os.path.join(self.dir, "c.sock")
        self.procs = []

    def tearDown(self):
        for p in self.procs:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=10)
        self.tmp.cleanup()

    def start(self, args, log):
        with open(log, "w") as f:
            p = subprocess.Popen([self.bin] + args, stdout=f, stderr=subprocess.STDOUT,
                                 stdin=subprocess.DEVNULL)
        self.procs.append(p)
        return p

    def coordinator(self, log):
        return self.start(["coordinator", "--bind", self.addr, "--checkpoint",
                           os.path.join(self.dir, "ckpt"), "--checkpoint-s", "0.2"] + FARM,
                          os.path.join(self.dir, log))

    def submit(self, client_id, out, log):
        return self.start(["submit", "--coordinator", self.addr, SCENE, "--out", out,
                           "--client-id", client_id] + RENDER, os.path.join(self.dir, log))

    def done_iterations(self):
        r = subprocess.run([self.bin, "status", "--coordinator", self.addr, "--wait-s", "1"],
                           capture_output=True, text=True, timeout=10)
        try:
            return int((json.loads(r.stdout).get("job") or {}).get("iterations_done", 0))
        except ValueError:
            return 0

    def wait_until(self, what, check):
        deadline = time.monotonic() + TIMEOUT_S
        while not check():
            self.assertLess(time.monotonic(), deadline, "timed out waiting for " + what)
            time.sleep(0.1)

    def interrupt_and_resume(self, second_id):
        """Runs the job to mid-way, stops coordinator and submit, starts both again (the
        second submit with `second_id`); returns (the second submit, its output, log)."""
        ref = os.path.join(self.dir, "ref.exr")
        subprocess.run([self.bin, "render", SCENE, "--in-process", "--out", ref] + RENDER,
                       check=True, capture_output=True, timeout=TIMEOUT_S)
        c1 = self.coordinator("c1.log")
        self.start(["worker", "--connect", self.addr, "--name", "w"],
                   os.path.join(self.dir, "w.log"))
        s1 = self.submit("job-7", os.path.join(self.dir, "first.exr"), "s1.log")
        self.wait_until("progress", lambda: self.done_iterations() >= 30)
        self.assertIsNone(s1.poll(), "the job ended before it could be interrupted")
        c1.send_signal(signal.SIGTERM)
        self.assertEqual(c1.wait(timeout=TIMEOUT_S), 143)
        s1.send_signal(signal.SIGTERM)
        s1.wait(timeout=TIMEOUT_S)
        c2 = self.coordinator("c2.log")
        out = os.path.join(self.dir, "second.exr")
        s2 = self.submit(second_id, out, "s2.log")
        return c2, s2, out, ref

    def test_same_id_gets_the_resumed_job(self):
        c2, s2, out, ref = self.interrupt_and_resume("job-7")
        self.assertEqual(s2.wait(timeout=TIMEOUT_S), 0)
        with open(out, "rb") as a, open(ref, "rb") as b:
            self.assertTrue(a.read() == b.read(), "not bit-identical to the in-process render")
        with open(os.path.splitext(out)[0] + ".json") as f:
            self.assertGreater(json.load(f)["iterations_from_checkpoint"], 0)
        with open(os.path.join(self.dir, "s2.log")) as f:
            self.assertIn("resumed from a checkpoint", f.read())
        c2.send_signal(signal.SIGINT)
        c2.wait(timeout=TIMEOUT_S)
        with open(os.path.join(self.dir, "c2.log")) as f:
            self.assertNotIn("job 2", f.read(), "a second job was started")

    def test_another_id_is_another_client(self):
        c2, s2, out, ref = self.interrupt_and_resume("job-8")
        c2_log = os.path.join(self.dir, "c2.log")
        def second_job():
            with open(c2_log) as f:
                return re.search(r"job 2\b", f.read())
        self.wait_until("a second job", second_job)
        s2.send_signal(signal.SIGINT)
        s2.wait(timeout=TIMEOUT_S)


if __name__ == "__main__":
    unittest.main()
