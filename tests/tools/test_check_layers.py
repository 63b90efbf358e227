#!/usr/bin/env python3
"""tools/check_layers.py on small trees made for each case: a clean tree passes, and an
upward include, a peer include, a renderer header in proto/, an upward or forbidden link and
the repository root on an include path each fail, naming the file and line. Last, the real
repository passes.

Run: python3 tests/tools/test_check_layers.py"""

import os
import subprocess
import sys
import tempfile
import textwrap
import unittest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(ROOT, "tools", "check_layers.py")

# A miniature of the repository that obeys every rule.
CLEAN = {
    "CMakeLists.txt": """
        add_library(lumenfarm_warnings INTERFACE)
        add_library(lumenfarm::warnings ALIAS lumenfarm_warnings)
    """,
    "util/CMakeLists.txt": """
        add_library(lumenfarm_util memory.cpp)
        add_library(lumenfarm::util ALIAS lumenfarm_util)
        lumenfarm_headers(lumenfarm_util util DIRS util)
        target_link_libraries(lumenfarm_util PRIVATE lumenfarm::warnings)
    """,
    "util/memory.h": "#pragma once\n#include <cstdint>\n",
    "util/memory.cpp": '#include "util/memory.h"\n',
    "core/CMakeLists.txt": """
        add_library(lumenfarm_settings settings.cpp)
        add_library(lumenfarm::settings ALIAS lumenfarm_settings)
        add_library(lumenfarm_film film.cpp)
        add_library(lumenfarm::film ALIAS lumenfarm_film)
        add_library(lumenfarm_core scene.cpp)  # the renderer
        add_library(lumenfarm::core ALIAS lumenfarm_core)
        lumenfarm_headers(lumenfarm_film film FILES core/film.h core/math.h)
        target_link_libraries(lumenfarm_core PUBLIC lumenfarm::settings lumenfarm::film
          lumenfarm::util PRIVATE embree)
    """,
    "core/settings.h": "#pragma once\n",
    "core/settings.cpp": '#include "core/settings.h"\n',
    "core/math.h": "#pragma once\n",
    "core/film.h": '#pragma once\n#include "core/math.h"\n',
    "core/film.cpp": '#include "core/film.h"\n',
    "core/scene.h": '#pragma once\n#include "core/film.h"\n#include "util/memory.h"\n',
    "core/scene.cpp": '#include "core/scene.h"\n#include <vector>\n',
    "core/accel.cpp": "#include <embree3/rtcore.h>\n",
    "proto/CMakeLists.txt": """
        add_library(lumenfarm_proto codec.cpp)
        add_library(lumenfarm::proto ALIAS lumenfarm_proto)
        target_link_libraries(lumenfarm_proto PUBLIC lumenfarm::settings lumenfarm::film
          lumenfarm::util)
    """,
    "proto/codec.h": '#pragma once\n#include "core/settings.h"\n#include "core/film.h"\n',
    "proto/codec.cpp": '#include "proto/codec.h"\n#include "proto/lumenfarm.pb.h"\n',
    "net/CMakeLists.txt": """
        add_library(lumenfarm_net dealer.cpp)
        add_library(lumenfarm::net ALIAS lumenfarm_net)
        target_link_libraries(lumenfarm_net PUBLIC lumenfarm::proto PRIVATE cppzmq)
    """,
    "net/dealer.cpp": '#include <zmq.hpp>\n#include "proto/codec.h"\n',
    "worker/CMakeLists.txt": """
        add_library(lumenfarm_worker worker.cpp)
        add_library(lumenfarm::worker ALIAS lumenfarm_worker)
        target_link_libraries(lumenfarm_worker PUBLIC lumenfarm::proto
          PRIVATE lumenfarm::core lumenfarm::net)
    """,
    "worker/worker.h": "#pragma once\n",
    "worker/worker.cpp": ('#include "worker/worker.h"\n#include "core/scene.h"\n'
                          '#include "proto/codec.h"\n'),
    "coordinator/CMakeLists.txt": """
        add_library(lumenfarm_local local.cpp)
        add_library(lumenfarm::local ALIAS lumenfarm_local)
        add_library(lumenfarm_scheduler scheduler.cpp)
        target_link_libraries(lumenfarm_scheduler PUBLIC lumenfarm::local lumenfarm::proto)
    """,
    "coordinator/scheduler.h": '#pragma once\n#include "proto/codec.h"\n',
    "coordinator/scheduler.cpp": '#include "coordinator/scheduler.h"\n',
    "coordinator/local.cpp": '#include "core/scene.h"\n',
    "app/CMakeLists.txt": """
        add_executable(lumenfarm main.cpp)
        target_link_libraries(lumenfarm PRIVATE lumenfarm_scheduler lumenfarm::worker)
    """,
    "app/main.cpp": '#include "coordinator/scheduler.h"\n#include "worker/worker.h"\n',
    # Not layers: never checked.
    "tests/test.cpp": '#include "app/main.cpp"\n',
}


class CheckLayers(unittest.TestCase):
    def run_on(self, changes):
        """Runs the script on CLEAN with `changes` (path: text, None deletes; a text
        starting with '+' is appended to the file)."""
        with tempfile.TemporaryDirectory() as root:
            files = dict(CLEAN)
            for path, text in changes.items():
                if text is None:
                    files.pop(path)
                elif text.startswith("+"):
                    files[path] = files[path] + text[1:]
                else:
                    files[path] = text
            for path, text in files.items():
                full = os.path.join(root, path)
                os.makedirs(os.path.dirname(full), exist_ok=True)
                with open(full, "w") as f:
                    f.write(textwrap.dedent(text))
            p = subprocess.run([sys.executable, SCRIPT, "--root", root],
                               capture_output=True, text=True, timeout=60)
            return p.returncode, p.stdout

    def assertFails(self, changes, where, *words):
        code, out = self.run_on(changes)
        self.assertEqual(code, 1, out)
        self.assertIn(where, out)
        for w in words:
            self.assertIn(w, out)

    def test_clean_tree_passes(self):
        code, out = self.run_on({})
        self.assertEqual(code, 0, out)
        self.assertIn("OK", out)

    def test_upward_include_fails(self):
        self.assertFails({"worker/worker.h": '+#include "app/options.h"\n'},
                         "worker/worker.h:2:", "app/options.h", "above")
        self.assertFails({"util/memory.cpp": '+#include "core/scene.h"\n'},
                         "util/memory.cpp:2:", "above")

    def test_peer_include_fails(self):
        self.assertFails({"worker/worker.cpp": '+#include "coordinator/scheduler.h"\n'},
                         "worker/worker.cpp:4:", "peers")
        self.assertFails({"coordinator/local.cpp": '+#include "worker/worker.h"\n'},
                         "coordinator/local.cpp:2:", "peers")

    def test_relative_include_is_resolved(self):
        self.assertFails({"worker/worker.cpp": '+#include "../coordinator/scheduler.h"\n'},
                         "worker/worker.cpp:4:", "coordinator/scheduler.h", "peers")

    def test_renderer_header_in_proto_fails(self):
        self.assertFails({"proto/codec.h": '+#include "core/scene.h"\n'},
                         "proto/codec.h:4:", "core/scene.h", "settings")

    def test_plain_core_header_including_the_renderer_fails(self):
        self.assertFails({"core/film.h": '+#include "core/scene.h"\n'},
                         "core/film.h:3:", "lumenfarm::film")

    def test_tests_are_not_a_layer(self):
        self.assertFails({"core/scene.cpp": '+#include "tests/core/util.h"\n'},
                         "core/scene.cpp:3:", "not a layer")

    def test_zmq_outside_net_fails(self):
        self.assertFails({"worker/worker.cpp": "+#include <zmq.hpp>\n"},
                         "worker/worker.cpp:4:", "ZeroMQ")

    def test_upward_link_fails(self):
        self.assertFails({"core/CMakeLists.txt": "+target_link_libraries(lumenfarm_core "
                          "PRIVATE lumenfarm::proto)\n"}, "core/CMakeLists.txt:", "above")

    def test_peer_link_fails(self):
        self.assertFails({"worker/CMakeLists.txt": "+target_link_libraries(lumenfarm_worker "
                          "PRIVATE lumenfarm_scheduler)\n"}, "worker/CMakeLists.txt:",
                         "peers")

    def test_proto_linking_the_renderer_fails(self):
        self.assertFails({"proto/CMakeLists.txt": "+target_link_libraries(lumenfarm_proto "
                          "PUBLIC lumenfarm::core)\n"}, "proto/CMakeLists.txt:6:",
                         "do not link the renderer")
        self.assertFails({"net/CMakeLists.txt": "+target_link_libraries(lumenfarm::net "
                          "PUBLIC\n  lumenfarm::core)\n"}, "net/CMakeLists.txt:5:",
                         "do not link the renderer")

    def test_repository_root_on_an_include_path_fails(self):
        self.assertFails({"worker/CMakeLists.txt": "+target_include_directories("
                          "lumenfarm_worker PUBLIC ${PROJECT_SOURCE_DIR})\n"},
                         "worker/CMakeLists.txt:", "repository root")

    def test_headers_of_another_folder_fail(self):
        self.assertFails({"worker/CMakeLists.txt": "+lumenfarm_headers(lumenfarm_worker "
                          "worker DIRS worker coordinator)\n"}, "worker/CMakeLists.txt:",
                         "coordinator")

    def test_repository_passes(self):
        p = subprocess.run([sys.executable, SCRIPT], capture_output=True, text=True,
                           timeout=60)
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)


if __name__ == "__main__":
    unittest.main()
