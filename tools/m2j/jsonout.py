"""JSON output (numbers as Python's shortest round-trip repr; integral values without ".0")."""

import json


def fmt_number(x):
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    if x == int(x) and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


def to_json(value, indent=0):
    pad = "  " * indent
    if isinstance(value, dict):
        if not value:
            return "{}"
        items = []
        for k, v in value.items():
            items.append("%s  %s: %s" % (pad, json.dumps(k), to_json(v, indent + 1)))
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(value, list):
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return "[" + ", ".join(fmt_number(v) for v in value) + "]"
        if not value:
            return "[]"
        return ("[\n" + ",\n".join(pad + "  " + to_json(v, indent + 1) for v in value)
                + "\n" + pad + "]")
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (bool, int, float)):
        return fmt_number(value)
    raise TypeError(type(value))
