#!/usr/bin/env python3
"""Convert a Mitsuba scene (XML, versions 3.x/2.x and 0.5/0.6) into lumenfarm scene JSON.

Usage: python3 tools/mitsuba2json.py IN.xml OUT.json [--assets-root DIR] [-D NAME=VALUE ...]
       [--any-integrator] [--all-errors] ...

The conversion is exact or it fails: every element, attribute and parameter of the input is
either translated into the vocabulary of scenes/FORMAT.md with the same meaning it has in
Mitsuba, or rejected with an error that names the XML element and its line. Render settings
(integrator max_depth, sampler sample_count) have no place in the scene format; they are
printed as notes on stderr. See tools/README.md for the rules.

Standard library only.
"""

import os
import sys

# The converter is the package tools/m2j/ beside this file (found from any working directory).
if __name__ == "__main__":
    sys.dont_write_bytecode = True   # leave no __pycache__ in tools/
_here = os.path.dirname(os.path.abspath(__file__))
if _here not in sys.path:
    sys.path.insert(0, _here)

from m2j import *  # noqa: E402,F401,F403  (the API: convert_file, ConversionError, to_json, ...)
from m2j.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
