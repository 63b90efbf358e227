"""mitsuba2json as a package: Mitsuba XML scenes to lumenfarm scene JSON, one module per Mitsuba
plugin family (as Mitsuba 3's source tree has them). tools/mitsuba2json.py is the command line.

  xmlparse     the XML tree, 0.x version upgrade, $parameters, number parsers
  transforms   <transform> and matrices
  bsdfs, ior   materials and their named IORs / conductor presets
  textures     bitmap textures
  shapes       shapes and meshes
  emitters     area, point and envmap emitters
  sensors      the sensor, film, rfilter and sampler
  integrators  integrators (render settings, printed as notes)
  props        the parameters of one object
  core         state, errors (--all-errors collection), notes and substitutions, asset paths
  converter    the scene's top level and convert_file
  jsonout      the JSON writer
  cli          the command line

Standard library only.
"""

from .cli import main
from .converter import FORMAT_ID, Converter, convert_file
from .emitters import D65_RGB
from .errors import ConversionError
from .ior import CONDUCTOR_RGB, NAMED_IOR
from .jsonout import fmt_number, to_json
from .props import Props
from .transforms import RIGID_TOL, SIMILARITY_TOL
from .xmlparse import OBJECT_TAGS, OTHER_TAGS, PROPERTY_TAGS, TRANSFORM_OPS, Node

__all__ = ["CONDUCTOR_RGB", "D65_RGB", "FORMAT_ID", "NAMED_IOR", "OBJECT_TAGS", "OTHER_TAGS",
           "PROPERTY_TAGS", "RIGID_TOL", "SIMILARITY_TOL", "TRANSFORM_OPS", "ConversionError",
           "Converter", "Node", "Props", "convert_file", "fmt_number", "main", "to_json"]
