#!/usr/bin/env python3
"""The command line's help against the README: every verb answers `--help`, `-h` and
`lumenfarm help VERB` with its usage and exit 0, and every `--flag` in the README's
```sh usage blocks for a verb (a line `lumenfarm VERB ...` or `.../lumenfarm VERB ...`,
with its `\\` continuation lines) appears in `lumenfarm VERB --help`.

Run: python3 tests/tools/test_readme_usage.py   (LUMENFARM_BIN overrides the binary)."""

import os
import re
import subprocess
import unittest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.environ.get("LUMENFARM_BIN", os.path.join(ROOT, "build", "ci", "app", "lumenfarm"))
VERBS = ["render", "coordinator", "worker", "submit", "jobs", "cancel", "status",
         "keygen", "study", "help"]


def run(*args):
    return subprocess.run([BIN, *args], capture_output=True, text=True, timeout=30)


def readme_usages(text):
    """(verb, line, flags) for each lumenfarm command in the README's ```sh blocks."""
    out = []
    for block in re.findall(r"```sh\n(.*?)```", text, re.S):
        joined = re.sub(r"\\\n", " ", block)
        for line in joined.splitlines():
            line = line.split("#", 1)[0]
            m = re.match(r"\s*(?:\S*/)?lumenfarm\s+([a-z]+)\b(.*)", line)
            if m:
                out.append((m.group(1), line.strip(), re.findall(r"--[a-z][a-z0-9-]*",
                                                                 m.group(2))))
    return out


class HelpTest(unittest.TestCase):
    def test_every_verb_has_help(self):
        for verb in VERBS:
            for args in ([verb, "--help"], [verb, "-h"], ["help", verb]):
                r = run(*args)
                self.assertEqual(r.returncode, 0, f"{args}: {r.stderr}")
                self.assertIn(f"usage: lumenfarm {verb}", r.stdout, args)
        r = run("help")
        self.assertEqual(r.returncode, 0)
        for verb in VERBS:
            self.assertIn(f"usage: lumenfarm {verb}", r.stdout)
        self.assertEqual(run("help", "nonsense").returncode, 2)
        self.assertEqual(run("render", "--nonsense").returncode, 2)

    def test_readme_flags_are_in_the_help(self):
        with open(os.path.join(ROOT, "README.md")) as f:
            usages = readme_usages(f.read())
        self.assertGreater(len(usages), 5)
        helps = {}
        missing = []
        for verb, line, flags in usages:
            self.assertIn(verb, VERBS, f"README: unknown verb in: {line}")
            if verb not in helps:
                helps[verb] = run(verb, "--help").stdout
            for flag in flags:
                if not re.search(re.escape(flag) + r"(?![a-z0-9-])", helps[verb]):
                    missing.append(f"{verb} {flag}")
        self.assertEqual(missing, [], "README flags missing from the help text")

    def test_the_parser_finds_flags(self):
        # The check itself can fail: a made-up flag in a usage block is found.
        usages = readme_usages("```sh\nlumenfarm jobs --coordinator A \\\n  --bogus\n```\n")
        self.assertEqual(usages, [("jobs", "lumenfarm jobs --coordinator A    --bogus",
                                   ["--coordinator", "--bogus"])])


if __name__ == "__main__":
    unittest.main()
