#!/usr/bin/env python3
"""The Kubernetes manifests in deploy/kubernetes/ and the lumenfarm command lines in deploy/.

1. Every manifest (and the Secrets that make-secrets.sh prints) passes `kubernetes-validate
   --strict` (the Kubernetes API's JSON schemas, shipped in the PyPI package) for the
   versions in KUBERNETES_VERSIONS, and a manifest with a wrong field fails it (the check
   can fail).
2. What the schemas cannot say: the coordinator is a Deployment of 1 replica with the
   Recreate strategy, its checkpoint on a PersistentVolumeClaim, a Service in front; every
   worker container is Guaranteed QoS with whole CPUs (requests = limits, integer cpu); the
   keys come from Secrets.
3. Every `lumenfarm ...` command line in the manifests' command/args is accepted by this
   build's binary: it is run with one unknown flag appended, so the binary parses (and
   checks) every real flag and value first and stops at the last one with "unknown option"
   (exit 2) without doing anything; and each flag appears in the verb's usage
   (`lumenfarm --help`, and `lumenfarm VERB --help` where the binary has it). The flags of
   the batch script deploy/slurm/lumenfarm.sbatch get the usage check too (the Slurm test
   runs it for real).

kubernetes-validate (pinned in requirements-kubernetes.txt) is installed with pip into a
virtual environment that this test makes (python3 -m venv; Debian: python3-venv) in
LUMENFARM_K8S_VENV (default: a folder beside this build's binary), then it runs itself
again with that environment's python. It skips (exit 77) only when PyPI cannot be reached.
  LUMENFARM_BIN=build/ci/app/lumenfarm python3 tests/deploy/test_kubernetes.py
"""
import glob
import json
import os
import re
import socket
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
K8S = os.path.join(REPO, "deploy", "kubernetes")
SBATCH = os.path.join(REPO, "deploy", "slurm", "lumenfarm.sbatch")
REQUIREMENTS = os.path.join(HERE, "requirements-kubernetes.txt")
KUBERNETES_VERSIONS = ["1.29.0", "1.37.0"]
DRY_FLAG = "--lumenfarm-dry-check"
SKIP = 77


def binary():
    b = os.environ.get("LUMENFARM_BIN")
    if not b or not os.path.exists(b):
        sys.exit("set LUMENFARM_BIN to the lumenfarm binary")
    return os.path.abspath(b)


def pypi_reachable():
    index = os.environ.get("PIP_INDEX_URL", "https://pypi.org/simple")
    host = re.sub(r"^[a-z]+://([^/:]+).*$", r"\1", index)
    try:
        socket.create_connection((host, 443), timeout=10).close()
        return True
    except OSError:
        return False


def bootstrap():
    """Makes (or reuses) the virtual environment and runs this file with its python."""
    venv = os.environ.get("LUMENFARM_K8S_VENV") or os.path.join(
        os.path.dirname(binary()), "..", "deploy-venv")
    venv = os.path.abspath(venv)
    python = os.path.join(venv, "bin", "python")
    stamp = os.path.join(venv, "requirements.done")
    with open(REQUIREMENTS) as f:
        wanted = f.read()
    have = open(stamp).read() if os.path.exists(stamp) else None
    if have != wanted:
        r = subprocess.run([sys.executable, "-m", "venv", "--clear", venv],
                           capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit("python3 -m venv failed (Debian: apt-get install python3-venv):\n" +
                     r.stderr)
        r = subprocess.run([python, "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
                            "-r", REQUIREMENTS], capture_output=True, text=True, timeout=300)
        if r.returncode != 0:
            if not pypi_reachable():
                print("SKIP: PyPI is unreachable, kubernetes-validate cannot be installed:\n" +
                      r.stderr[-2000:])
                sys.exit(SKIP)
            sys.exit("pip install -r %s failed:\n%s" % (REQUIREMENTS, r.stderr))
        with open(stamp, "w") as f:
            f.write(wanted)
    env = dict(os.environ, LUMENFARM_K8S_INSIDE="1")
    os.execve(python, [python, os.path.abspath(__file__)] + sys.argv[1:], env)


# --- what the tests read ---------------------------------------------------------------

def load_manifests():
    import yaml  # from the virtual environment (PyYAML comes with kubernetes-validate)
    docs = []
    for path in sorted(glob.glob(os.path.join(K8S, "*.yaml"))):
        with open(path) as f:
            for d in yaml.safe_load_all(f):
                if d:
                    docs.append((os.path.basename(path), d))
    return docs


def pod_spec(doc):
    kind = doc.get("kind")
    if kind in ("Deployment", "StatefulSet", "DaemonSet", "Job", "ReplicaSet"):
        return doc["spec"]["template"]["spec"]
    if kind == "CronJob":
        return doc["spec"]["jobTemplate"]["spec"]["template"]["spec"]
    if kind == "Pod":
        return doc["spec"]
    return None


def lumenfarm_commands(docs):
    """(where, argv) of every container whose command runs lumenfarm."""
    out = []
    for name, doc in docs:
        spec = pod_spec(doc)
        if not spec:
            continue
        for c in spec.get("initContainers", []) + spec.get("containers", []):
            argv = [str(a) for a in c.get("command", []) + c.get("args", [])]
            if argv and os.path.basename(argv[0]) == "lumenfarm":
                env = {e["name"]: "test-" + e["name"].lower() for e in c.get("env", [])}
                # Kubernetes expands $(VAR) in command and args from the container's env.
                argv = [re.sub(r"\$\(([A-Za-z_][A-Za-z0-9_]*)\)",
                               lambda m: env.get(m.group(1), m.group(0)), a) for a in argv]
                out.append(("%s %s/%s container %s" % (name, doc["kind"],
                                                        doc["metadata"]["name"], c["name"]),
                            argv))
    return out


def usage_flags(bin_path, verb):
    """The flags the usage text gives `verb` (and `lumenfarm VERB --help`, if it exists)."""
    text = subprocess.run([bin_path, "--help"], capture_output=True, text=True).stdout
    lines = text.splitlines()
    synopsis = {}
    current = None
    for line in lines:
        m = re.match(r"^(?:usage: |  )lumenfarm (\w+)", line)  # either usage layout
        if m:
            current = m.group(1)
            synopsis[current] = line
        elif current and line.startswith("   ") and line.strip():
            synopsis[current] += " " + line
        else:
            current = None
    flags = set(re.findall(r"--[a-z][a-z0-9-]*", synopsis.get(verb, "")))
    # The prose: "VERB: ... --flag" lines, and the shared lists.
    for line in lines:
        if line.startswith(verb + ":") or line.startswith(verb + " "):
            flags |= set(re.findall(r"--[a-z][a-z0-9-]*", line))
    text_after = lambda start: "\n".join(
        l for l in lines[next((i for i, l in enumerate(lines) if l.startswith(start)),
                              len(lines)):][:3])
    if "[farm flags]" in synopsis.get(verb, ""):
        flags |= set(re.findall(r"--[a-z][a-z0-9-]*", text_after("farm flags:")))
    if "[render flags]" in synopsis.get(verb, ""):
        flags |= set(re.findall(r"--[a-z][a-z0-9-]*", synopsis.get("render", "")))
        flags -= {"--workers", "--in-process", "--threads"}
    r = subprocess.run([bin_path, verb, "--help"], capture_output=True, text=True)
    if r.returncode == 0:
        flags |= set(re.findall(r"--[a-z][a-z0-9-]*", r.stdout + r.stderr))
    return flags


def sbatch_commands():
    """(verb, flags) of each lumenfarm command in the batch script."""
    with open(SBATCH) as f:
        text = f.read().replace("\\\n", " ")
    out = []
    for line in text.splitlines():
        if line.lstrip().startswith("#"):
            continue
        for m in re.finditer(r'"\$(?:bin|0)" (coordinator|worker|submit|keygen)\b([^&;|]*)',
                             line):
            out.append((m.group(1), re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", m.group(2))))
    return out


class Manifests(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.bin = binary()
        cls.docs = load_manifests()
        cls.tmp = tempfile.TemporaryDirectory()
        cls.secrets = os.path.join(cls.tmp.name, "secrets.yaml")
        r = subprocess.run(["bash", os.path.join(K8S, "make-secrets.sh")],
                           env=dict(os.environ, LUMENFARM_BIN=cls.bin),
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        with open(cls.secrets, "w") as f:
            f.write(r.stdout)
        cls.validate = os.path.join(os.path.dirname(sys.executable), "kubernetes-validate")

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def kinds(self, kind):
        return [d for _, d in self.docs if d.get("kind") == kind]

    def run_validate(self, files, version):
        return subprocess.run([self.validate, "--strict", "--quiet", "-k", version] + files,
                              capture_output=True, text=True)

    def test_schemas(self):
        files = sorted(glob.glob(os.path.join(K8S, "*.yaml"))) + [self.secrets]
        self.assertGreaterEqual(len(files), 5)
        for v in KUBERNETES_VERSIONS:
            r = self.run_validate(files, v)
            self.assertEqual(r.returncode, 0, "Kubernetes %s:\n%s%s" % (v, r.stdout, r.stderr))

    def test_a_wrong_field_fails_validation(self):
        with open(os.path.join(K8S, "workers.yaml")) as f:
            text = f.read()
        bad = os.path.join(self.tmp.name, "bad.yaml")
        with open(bad, "w") as f:
            f.write(text.replace("terminationGracePeriodSeconds:", "terminationGracePeriod:"))
        r = self.run_validate([bad], KUBERNETES_VERSIONS[-1])
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("terminationGracePeriod", r.stdout + r.stderr)

    def test_secrets_hold_keygen_keys(self):
        import base64
        import yaml
        with open(self.secrets) as f:
            docs = [d for d in yaml.safe_load_all(f) if d]
        names = {d["metadata"]["name"]: d["data"] for d in docs}
        self.assertEqual(set(names["lumenfarm-coordinator-key"]),
                         {"coordinator.key", "coordinator.pub"})
        self.assertEqual(set(names["lumenfarm-client-key"]), {"client.key", "client.pub"})
        for data in names.values():
            for v in data.values():
                self.assertEqual(len(base64.b64decode(v).decode().strip()), 40)  # Z85

    def test_coordinator(self):
        (dep,) = [d for d in self.kinds("Deployment")
                  if d["metadata"]["name"] == "lumenfarm-coordinator"]
        self.assertEqual(dep["spec"]["replicas"], 1)
        self.assertEqual(dep["spec"]["strategy"]["type"], "Recreate")
        spec = pod_spec(dep)
        (c,) = spec["containers"]
        args = c["args"]
        checkpoint = args[args.index("--checkpoint") + 1]
        mount = [m for m in c["volumeMounts"] if m["mountPath"] == checkpoint]
        self.assertEqual(len(mount), 1, "the checkpoint folder is a mounted volume")
        (vol,) = [v for v in spec["volumes"] if v["name"] == mount[0]["name"]]
        claim = vol["persistentVolumeClaim"]["claimName"]
        self.assertIn(claim, [d["metadata"]["name"] for d in self.kinds("PersistentVolumeClaim")])
        self.assertIn("--curve-keys", args)
        (svc,) = [s for s in self.kinds("Service")
                  if s["metadata"]["name"] == "lumenfarm-coordinator"]
        self.assertEqual(svc["spec"]["selector"], dep["spec"]["selector"]["matchLabels"])

    def test_workers_guaranteed_whole_cpus(self):
        workers = [d for d in self.kinds("Deployment")
                   if d["metadata"]["name"] == "lumenfarm-worker"]
        self.assertEqual(len(workers), 1)
        spec = pod_spec(workers[0])
        for c in spec.get("initContainers", []) + spec["containers"]:
            res = c["resources"]
            for r in ("cpu", "memory"):
                self.assertEqual(str(res["requests"][r]), str(res["limits"][r]),
                                 "%s: %s requests = limits (Guaranteed QoS)" % (c["name"], r))
            self.assertRegex(str(res["limits"]["cpu"]), r"^[1-9][0-9]*$",
                             "%s: a whole number of CPUs (static CPU manager)" % c["name"])

    def test_keys_from_secrets(self):
        secrets = set()
        for name, doc in self.docs:
            spec = pod_spec(doc)
            for v in (spec or {}).get("volumes", []):
                for s in v.get("projected", {}).get("sources", []):
                    if "secret" in s:
                        secrets.add(s["secret"]["name"])
        self.assertEqual(secrets, {"lumenfarm-coordinator-key", "lumenfarm-client-key"})

    def test_command_lines_are_accepted(self):
        commands = lumenfarm_commands(self.docs)
        verbs = sorted(argv[1] for _, argv in commands)
        self.assertEqual(verbs, ["coordinator", "submit", "worker"])
        for where, argv in commands:
            r = subprocess.run([self.bin] + argv[1:] + [DRY_FLAG], capture_output=True,
                               text=True, timeout=20)
            self.assertEqual(r.returncode, 2, "%s: %s\n%s" % (where, argv, r.stderr))
            self.assertIn("unknown option '%s'" % DRY_FLAG, r.stderr,
                          "%s: %s is refused before its end" % (where, " ".join(argv)))
            known = usage_flags(self.bin, argv[1])
            for a in argv[2:]:
                if a.startswith("--"):
                    self.assertIn(a, known, "%s: %s is not in `lumenfarm %s`'s usage" %
                                  (where, a, argv[1]))

    def test_a_wrong_flag_is_caught(self):
        # The dry check itself can fail: a misspelt flag stops the parse before DRY_FLAG.
        r = subprocess.run([self.bin, "worker", "--conect", "tcp://x:1", DRY_FLAG],
                           capture_output=True, text=True, timeout=20)
        self.assertEqual(r.returncode, 2)
        self.assertNotIn(DRY_FLAG, r.stderr)
        self.assertNotIn("--conect", usage_flags(self.bin, "worker"))

    def test_sbatch_flags_in_usage(self):
        commands = sbatch_commands()
        self.assertEqual(sorted({v for v, _ in commands}),
                         ["coordinator", "keygen", "submit", "worker"])
        for verb, flags in commands:
            known = usage_flags(self.bin, verb)
            for fl in flags:
                self.assertIn(fl, known, "lumenfarm.sbatch: %s %s is not in the usage" %
                              (verb, fl))


if __name__ == "__main__":
    if not os.environ.get("LUMENFARM_K8S_INSIDE"):
        bootstrap()
    unittest.main()
