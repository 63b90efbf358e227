#!/usr/bin/env python3
"""Checks that dependencies run one way (README.md, "Layout").

Folders are layers, bottom to top:

    1  util/                    system facts, the input-file checks, the usage error
    2  core/                    the renderer; inside it lumenfarm::settings (settings.h)
                                and lumenfarm::film (film.h, math.h), without Embree
    3  proto/                   messages, codec, fixed-point film, Transport
    4  net/                     the ZeroMQ transports
    5  worker/ | coordinator/   peers: neither includes the other
    6  http/                    the coordinator's status page, previews and metrics
    7  app/                     the commands and the binary

A file may include headers of its own folder and of folders below it, never of a peer or of
a folder above. proto/, net/ and http/ include of core/ only what lumenfarm::settings,
lumenfarm::film and lumenfarm::png own, and those headers include nothing else of core/. Only net/ includes
zmq.hpp, only core/accel.* includes Embree.

The CMakeLists.txt of each layer obey the same order: a lumenfarm target links only
targets of its own folder or of folders below it; lumenfarm::settings, lumenfarm::film,
lumenfarm::png, lumenfarm::proto, lumenfarm::net and lumenfarm::http do not link
lumenfarm::core; no layer puts the
repository root on an include path, and lumenfarm_headers() in a folder names only that
folder's headers.

usage: check_layers.py [--root DIR]
Prints one line per violation (file:line: what and the rule) and exits 1 if there is any.
Standard library only.
"""

import argparse
import os
import re
import sys

LAYERS = [
    ("util",),
    ("core",),
    ("proto",),
    ("net",),
    ("worker", "coordinator"),
    ("http",),
    ("app",),
]
LEVEL = {folder: i + 1 for i, peers in enumerate(LAYERS) for folder in peers}

# core/'s headers without the renderer behind them: those of lumenfarm::settings,
# lumenfarm::film and lumenfarm::png.
CORE_PLAIN = {"core/settings.h", "core/settings.cpp", "core/film.h", "core/film.cpp",
              "core/math.h", "core/png_writer.h", "core/png_writer.cpp"}
# Folders that may include of core/ only CORE_PLAIN (and must not link lumenfarm::core).
WITHOUT_RENDERER = {"proto", "net", "http"}
PLAIN_TARGETS = {"lumenfarm_settings", "lumenfarm_film", "lumenfarm_png"}
CORE_TARGET = "lumenfarm_core"
# Other top-level folders, which no layer may include.
NOT_LAYERS = {"tests", "bench", "tools", "deploy", "scenes", "build"}
# System headers only one place may include: (pattern, allowed path prefixes, what).
OWNED_SYSTEM_HEADERS = [
    (re.compile(r"^zmq(_addon)?\.hpp$|^zmq\.h$"), ("net/",), "ZeroMQ"),
    (re.compile(r"^embree\d/"), ("core/accel.",), "Embree"),
]

SOURCE_SUFFIXES = (".h", ".hpp", ".cpp", ".cc", ".inl")
INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]')


def describe(folder):
    level = LEVEL[folder]
    peers = [p for p in LAYERS[level - 1] if p != folder]
    return f"{folder}/ (layer {level})" + (f", a peer of {'/, '.join(peers)}/" if peers else "")


class Checker:
    def __init__(self, root):
        self.root = os.path.abspath(root)
        self.errors = []
        self.files = 0
        self.links = 0

    def error(self, path, line, message):
        self.errors.append(f"{os.path.relpath(path, self.root)}:{line}: {message}")

    # ---- includes -------------------------------------------------------------------

    def sources(self):
        for folder in LEVEL:
            top = os.path.join(self.root, folder)
            for dirpath, dirnames, filenames in os.walk(top):
                dirnames.sort()
                for name in sorted(filenames):
                    if name.endswith(SOURCE_SUFFIXES):
                        yield folder, os.path.join(dirpath, name)

    def included_path(self, path, target):
        """The repository path an #include "target" in `path` names."""
        here = os.path.dirname(path)
        beside = os.path.normpath(os.path.join(here, target))
        first = target.split("/")[0]
        if target.startswith(".") or (first not in LEVEL and first not in NOT_LAYERS
                                      and os.path.exists(beside)):
            return os.path.relpath(beside, self.root).replace(os.sep, "/")
        return os.path.normpath(target).replace(os.sep, "/")

    def check_include(self, folder, path, rel, line, target):
        inc = self.included_path(path, target)
        top = inc.split("/")[0]
        if inc.startswith(".."):
            self.error(path, line, f'includes "{target}", outside the repository')
            return
        if top in NOT_LAYERS:
            self.error(path, line, f'includes {inc}: {top}/ is not a layer; {folder}/ may '
                       f'include only its own folder and the layers below it')
            return
        if top not in LEVEL:
            return  # a generated or third-party header
        if top == folder:
            if rel in CORE_PLAIN and inc not in CORE_PLAIN:
                self.error(path, line, f"includes {inc}: {rel} belongs to lumenfarm::settings "
                           f"or lumenfarm::film, which include of core/ only "
                           f"{', '.join(sorted(h for h in CORE_PLAIN if h.endswith('.h')))}")
            return
        mine, theirs = LEVEL[folder], LEVEL[top]
        if theirs > mine:
            self.error(path, line, f"includes {inc}: {describe(folder)} may not include "
                       f"{describe(top)}, a layer above it")
        elif theirs == mine:
            self.error(path, line, f"includes {inc}: {folder}/ and {top}/ are peers "
                       f"(layer {mine}); neither includes the other")
        elif top == "core" and folder in WITHOUT_RENDERER and inc not in CORE_PLAIN:
            self.error(path, line, f"includes {inc}: {folder}/ does not link the renderer; of "
                       f"core/ it includes only "
                       f"{', '.join(sorted(h for h in CORE_PLAIN if h.endswith('.h')))} "
                       f"(lumenfarm::settings, lumenfarm::film, lumenfarm::png)")

    def check_system_include(self, path, rel, line, target):
        for pattern, allowed, what in OWNED_SYSTEM_HEADERS:
            if pattern.search(target) and not rel.startswith(allowed):
                self.error(path, line, f"includes <{target}>: only "
                           f"{' and '.join(a + '*' for a in allowed)} include {what}")

    def check_sources(self):
        for folder, path in self.sources():
            self.files += 1
            rel = os.path.relpath(path, self.root).replace(os.sep, "/")
            with open(path, encoding="utf-8", errors="replace") as f:
                for line, text in enumerate(f, 1):
                    m = INCLUDE.match(text)
                    if not m:
                        continue
                    if m.group(1) == '"':
                        self.check_include(folder, path, rel, line, m.group(2).strip())
                    else:
                        self.check_system_include(path, rel, line, m.group(2).strip())

    # ---- CMake ----------------------------------------------------------------------

    @staticmethod
    def commands(text):
        """(name, arguments, line) of every command call in a CMake file."""
        # Comments: '#' to the end of the line, outside quotes and bracket arguments.
        clean = []
        for raw in text.split("\n"):
            out, quoted = [], False
            for ch in raw:
                if ch == '"':
                    quoted = not quoted
                elif ch == "#" and not quoted:
                    break
                out.append(ch)
            clean.append("".join(out))
        text = "\n".join(clean)
        for m in re.finditer(r"\b([A-Za-z_][A-Za-z0-9_]*)\s*\(", text):
            depth, i = 1, m.end()
            while i < len(text) and depth:
                depth += {"(": 1, ")": -1}.get(text[i], 0)
                i += 1
            args = re.findall(r'"[^"]*"|[^\s()]+', text[m.end():i - 1])
            yield m.group(1).lower(), [a.strip('"') for a in args], text.count("\n", 0,
                                                                                m.start()) + 1

    def check_cmake(self):
        files = [("", os.path.join(self.root, "CMakeLists.txt"))]
        files += [(f, os.path.join(self.root, f, "CMakeLists.txt")) for f in LEVEL]
        parsed = []
        folder_of, alias = {}, {}
        for folder, path in files:
            if not os.path.exists(path):
                continue
            with open(path, encoding="utf-8") as f:
                calls = list(self.commands(f.read()))
            parsed.append((folder, path, calls))
            for name, args, _ in calls:
                if name in ("add_library", "add_executable") and args:
                    if len(args) >= 3 and args[1] == "ALIAS":
                        alias[args[0]] = args[2]
                    else:
                        folder_of[args[0]] = folder

        def resolve(name):
            return alias.get(name, name)

        for folder, path, calls in parsed:
            if not folder:
                continue
            for name, args, line in calls:
                if name == "target_link_libraries" and args:
                    self.check_links(folder, path, line, resolve(args[0]), args[1:],
                                     folder_of, resolve)
                elif name == "target_include_directories":
                    for a in args[1:]:
                        if re.fullmatch(r"\$\{(PROJECT|CMAKE)_SOURCE_DIR\}/?|\.\./?|\.\.",
                                        a):
                            self.error(path, line, f"puts the repository root ({a}) on an "
                                       f"include path: it lets {folder}/ include any folder; "
                                       f"use lumenfarm_headers()")
                elif name == "lumenfarm_headers" and len(args) >= 2:
                    for a in args[2:]:
                        if a in ("DIRS", "FILES"):
                            continue
                        if a.split("/")[0] != folder:
                            self.error(path, line, f"lumenfarm_headers names {a}: a library "
                                       f"in {folder}/ shows only {folder}/'s headers")

    def check_links(self, folder, path, line, target, deps, folder_of, resolve):
        for dep in deps:
            if not re.match(r"lumenfarm(::|_)", dep):
                continue
            self.links += 1
            dep_target = resolve(dep)
            theirs = folder_of.get(dep_target)
            if theirs is None:
                self.error(path, line, f"{target} links {dep}, which no layer's "
                           f"CMakeLists.txt defines")
                continue
            if theirs == "":
                continue  # the root's INTERFACE targets (warnings, sanitizers)
            if dep_target == CORE_TARGET and (folder in WITHOUT_RENDERER
                                              or target in PLAIN_TARGETS):
                self.error(path, line, f"{target} links {dep}: lumenfarm::settings, "
                           f"lumenfarm::film, lumenfarm::png, lumenfarm::proto, "
                           f"lumenfarm::net and lumenfarm::http do not "
                           f"link the renderer (Embree)")
                continue
            if theirs == folder or theirs not in LEVEL:
                continue
            mine, level = LEVEL[folder], LEVEL[theirs]
            if level > mine:
                self.error(path, line, f"{target} links {dep}: {describe(folder)} may not "
                           f"link {describe(theirs)}, a layer above it")
            elif level == mine:
                self.error(path, line, f"{target} links {dep}: {folder}/ and {theirs}/ are "
                           f"peers (layer {mine}); neither links the other")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--root", default=os.path.join(os.path.dirname(__file__), ".."),
                        help="the repository (default: the one holding this script)")
    args = parser.parse_args(argv)
    checker = Checker(args.root)
    checker.check_sources()
    checker.check_cmake()
    for e in checker.errors:
        print(e)
    if checker.errors:
        print(f"check_layers: {len(checker.errors)} violation(s) of the layer order "
              f"(tools/check_layers.py, README.md \"Layout\")", file=sys.stderr)
        return 1
    print(f"check_layers: OK ({checker.files} files, {checker.links} links)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
