#!/usr/bin/env python3
"""List the C++ function definitions in the repository's source folders that are longer
than N lines, longest first, one per line as `LINES file:line name`.

A function is every definition with a body: free functions, methods (in or out of their
class), constructors, operators, and lambdas assigned to a variable at namespace or class
scope. A lambda inside a function body is part of that function, as are local classes.
LINES counts from the first line of the declaration (its `template` line, if any) to the
line of the closing brace, both included.

The scanner is deliberately small: it blanks out comments, string and character literals
(raw strings included) and preprocessor lines, then matches braces and decides what each
top-level `{` opens from the tokens before it (namespace, class, function body, or an
initialiser). It does not preprocess, so a definition split over `#if` branches counts once
per branch.

    tools/function_lengths.py [--min N] [ROOT]

ROOT defaults to the repository that holds this script. tests/ and bench/ are not scanned.
"""

import argparse
import os
import re
import sys

SOURCE_FOLDERS = ("util", "core", "proto", "net", "worker", "coordinator", "http", "app")
SOURCE_SUFFIXES = (".cpp", ".cc", ".cxx", ".h", ".hpp", ".hh", ".inl", ".ipp")

# Words that can come right before a '(' without naming a function.
NOT_A_NAME = {
    "alignas", "alignof", "decltype", "noexcept", "sizeof", "static_assert", "requires",
    "throw", "typeid", "__attribute__", "__declspec", "return", "if", "while", "for",
    "switch", "catch", "void", "bool", "char", "int", "long", "short", "float", "double",
    "unsigned", "signed", "auto", "const", "volatile", "explicit",
}
SCOPE_KEYWORDS = {"class", "struct", "union"}
ACCESS_SPECIFIERS = {"public", "private", "protected"}


def blank(text):
    """Returns text of the same length and line structure with comments, literals and
    preprocessor lines replaced by spaces (literals keep their quotes so that a string
    still reads as one token)."""
    out = list(text)
    n = len(text)
    i = 0
    line_start = True  # only whitespace seen since the last newline

    def wipe(a, b, keep_ends=False):
        for k in range(a, b):
            if out[k] != "\n" and not (keep_ends and (k == a or k == b - 1)):
                out[k] = " "

    while i < n:
        c = text[i]
        if c == "\n":
            line_start = True
            i += 1
            continue
        if c in " \t\r\f\v":
            i += 1
            continue
        if line_start and c == "#":
            j = i
            while j < n:
                if text[j] == "\n" and text[j - 1] != "\\":
                    break
                if text.startswith("/*", j):  # a block comment may run past the line
                    end = text.find("*/", j + 2)
                    j = n if end < 0 else end + 2
                    continue
                j += 1
            wipe(i, j)
            i = j
            continue
        line_start = False
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            wipe(i, j)
            i = j
            continue
        if text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            wipe(i, j)
            i = j
            continue
        if c == '"':
            m = re.search(r'(?:\b|^)(?:u8|u|U|L)?R$', text[max(0, i - 3):i])
            if m:  # raw string R"delim( ... )delim"
                open_paren = text.find("(", i)
                delim = text[i + 1:open_paren]
                close = text.find(")" + delim + '"', open_paren)
                j = n if close < 0 else close + len(delim) + 2
            else:
                j = i + 1
                while j < n and text[j] != '"':
                    j += 2 if text[j] == "\\" else 1
                j = min(j + 1, n)
            wipe(i, j, keep_ends=True)
            i = j
            continue
        if c == "'":
            # A digit separator (1'000'000) follows a number; a character literal does not.
            k = i
            while k > 0 and (text[k - 1].isalnum() or text[k - 1] in "_.'"):
                k -= 1
            if k < i and text[k].isdigit():
                i += 1
                continue
            j = i + 1
            while j < n and text[j] != "'":
                j += 2 if text[j] == "\\" else 1
            j = min(j + 1, n)
            wipe(i, j, keep_ends=True)
            i = j
            continue
        i += 1
    return "".join(out)


TOKEN = re.compile(r'[A-Za-z_]\w*|\d[\w.\']*|::|->|"\s*"|\'\s*\'|\S')


def tokenize(clean):
    """Yields (text, line) for each token of blanked source."""
    line = 1
    pos = 0
    for m in TOKEN.finditer(clean):
        line += clean.count("\n", pos, m.start())
        pos = m.start()
        tok = m.group()
        if tok.startswith('"'):
            tok = '""'
        elif tok.startswith("'"):
            tok = "''"
        yield tok, line


def is_identifier(tok):
    return tok[0].isalpha() or tok[0] == "_"


def top_level(header):
    """Indices of the header's tokens outside (), [] and template <> brackets."""
    result = []
    depth = 0
    angle = 0
    after_operator = False
    for k, tok in enumerate(header):
        if tok in "([":
            if depth == 0 and angle == 0:
                result.append(k)
            depth += 1
        elif tok in ")]":
            depth -= 1
            if depth == 0 and angle == 0:
                result.append(k)
        elif depth == 0:
            if tok == "operator":
                after_operator = True
            elif not after_operator and tok == "<" and k > 0 and (
                    is_identifier(header[k - 1]) or header[k - 1] == ">"):
                angle += 1
            elif not after_operator and tok == ">" and angle > 0:
                angle -= 1
            elif angle == 0:
                result.append(k)
            if tok == "(":
                after_operator = False
    return result


def strip_template_prefix(header):
    """Drops leading `template <...>` clauses and attributes."""
    k = 0
    while k < len(header):
        if header[k] == "template" and k + 1 < len(header) and header[k + 1] == "<":
            depth = 0
            k += 1
            while k < len(header):
                if header[k] == "<":
                    depth += 1
                elif header[k] == ">":
                    depth -= 1
                    if depth == 0:
                        break
                k += 1
            k += 1
        elif header[k] == "[" and k + 1 < len(header) and header[k + 1] == "[":
            depth = 0
            while k < len(header):
                depth += {"[": 1, "]": -1}.get(header[k], 0)
                k += 1
                if depth == 0:
                    break
        else:
            break
    return header[k:]


def classify(header):
    """What a '{' after these tokens opens: ('namespace'|'class'|'skip'|'member-init',)
    or ('function', name)."""
    toks = [t for t, _ in header]
    if not toks:
        return ("skip",)
    if toks[0] == "namespace" or toks[:2] == ["inline", "namespace"] or (
            toks[0] == "extern" and len(toks) == 2 and toks[1] == '""'):
        return ("namespace",)
    body = strip_template_prefix(toks)
    if not body:
        return ("skip",)
    top = top_level(body)
    top_toks = [body[k] for k in top]

    # A lambda assigned to a variable: `auto f = [captures](params) ... {`.
    if "=" in top_toks:
        eq = top[top_toks.index("=")]
        if eq + 1 < len(body) and body[eq + 1] == "[" and body[eq - 1] != "operator":
            name = body[eq - 1] if eq > 0 else "?"
            return ("function", name + " (lambda)")

    # Where the parameter list starts: the first top-level '(' after a name.
    params = None
    for k in top:
        if body[k] != "(" or k == 0:
            continue
        prev = body[k - 1]
        if "operator" in body[max(0, k - 4):k]:
            params = k
            if prev == "operator" and body[k + 1] == ")":  # operator()(...)
                params = next(p for p in top if p > k + 1 and body[p] == "(")
            break
        if is_identifier(prev) and prev not in NOT_A_NAME:
            params = k
            break
        if is_identifier(prev):
            continue
        if prev == ">":  # a template specialisation's name: Foo<T>(...)
            params = k
            break
    if params is not None and not any(t in SCOPE_KEYWORDS | {"enum"} for t in
                                      body[:params] if t not in ("template",)):
        # After the parameter list: qualifiers, a trailing return type, or a constructor's
        # member initialisers, ending with ')' or '}' of the last initialiser.
        after = [body[k] for k in top if k > params]
        close = after.index(")") if ")" in after else None
        if close is not None:
            rest = after[close + 1:]
            if ":" in rest:
                last = body[-1]
                if last not in (")", "}"):
                    return ("member-init",)
            elif "=" in rest:
                return ("skip",)
            name = function_name(body, params)
            return ("function", name)
    if any(t in SCOPE_KEYWORDS for t in top_toks):
        if "=" in top_toks:  # struct Foo foo = {...}
            return ("skip",)
        return ("class", class_name(top_toks))
    return ("skip",)


def class_name(top_toks):
    for k, tok in enumerate(top_toks):
        if tok in SCOPE_KEYWORDS:
            for t in top_toks[k + 1:]:
                if is_identifier(t) and t not in ("final", "alignas"):
                    return t
    return ""


def function_name(body, params):
    """The qualified name that ends right before the parameter list at body[params]."""
    k = params - 1
    if "operator" in body[max(0, params - 4):params]:
        k = params - 1 - body[max(0, params - 4):params][::-1].index("operator")
        name = ["".join(body[k:params])]
        if body[k] == "operator" and params - k == 1:
            name = ["operator()"]
        elif len(name[0]) > 8 and is_identifier(name[0][8:]):
            name = ["operator " + name[0][8:]]
        k -= 1
    else:
        name = [body[k]]
        k -= 1
    while k >= 0:
        tok = body[k]
        if tok == "::" and is_identifier(name[0]) or tok == "~" and k == params - 2:
            name.insert(0, tok)
            k -= 1
        elif tok == ">" and (name[0] == "::" or k == params - 1):
            depth = 0
            start = k
            while k >= 0:
                depth += {">": 1, "<": -1}.get(body[k], 0)
                if depth == 0:
                    break
                k -= 1
            name.insert(0, "".join(body[k:start + 1]))
            k -= 1
        elif is_identifier(tok) and name[0] in ("::", "~") or (
                is_identifier(tok) and name[0].startswith("<")):
            name.insert(0, tok)
            k -= 1
        else:
            break
    return "".join(name)


def find_functions(path):
    with open(path, encoding="utf-8", errors="replace") as f:
        toks = list(tokenize(blank(f.read())))
    found = []

    def match(i):
        """Index of the '}' that closes toks[i] == '{'."""
        depth = 0
        while i < len(toks):
            if toks[i][0] == "{":
                depth += 1
            elif toks[i][0] == "}":
                depth -= 1
                if depth == 0:
                    return i
            i += 1
        return len(toks) - 1

    def scope(i, prefix):
        start = i
        paren = 0
        while i < len(toks):
            tok = toks[i][0]
            if tok in "([":
                paren += 1
            elif tok in ")]":
                paren -= 1
            elif tok == ";" and paren == 0:
                start = i + 1
            elif tok == ":" and i > start and toks[i - 1][0] in ACCESS_SPECIFIERS:
                start = i + 1
            elif tok == "}":
                return i
            elif tok == "{":
                kind = classify(toks[start:i]) if paren == 0 else ("skip",)
                if kind[0] == "namespace":
                    i = scope(i + 1, prefix)
                    start = i + 1
                elif kind[0] == "class":
                    i = scope(i + 1, prefix + kind[1] + "::" if kind[1] else prefix)
                    start = i + 1
                elif kind[0] == "function":
                    end = match(i)
                    name = kind[1]
                    if "::" not in name and prefix:
                        name = prefix + name
                    first = toks[start][1]
                    found.append((toks[end][1] - first + 1, first, name))
                    i = end
                    start = i + 1
                else:  # an initialiser (or a constructor's member initialiser)
                    i = match(i)
            i += 1
        return i

    i = 0
    while i < len(toks):  # a stray '}' at file level must not stop the scan
        i = scope(i, "") + 1
    return found


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--min", type=int, default=80,
                        help="list functions longer than this many lines (default 80)")
    parser.add_argument("root", nargs="?",
                        default=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    args = parser.parse_args()
    rows = []
    for folder in SOURCE_FOLDERS:
        top = os.path.join(args.root, folder)
        if not os.path.isdir(top):
            continue
        for dirpath, dirnames, filenames in os.walk(top):
            dirnames.sort()
            for filename in sorted(filenames):
                if not filename.endswith(SOURCE_SUFFIXES):
                    continue
                path = os.path.join(dirpath, filename)
                rel = os.path.relpath(path, args.root)
                for lines, line, name in find_functions(path):
                    if lines > args.min:
                        rows.append((lines, rel, line, name))
    rows.sort(key=lambda r: (-r[0], r[1], r[2]))
    for lines, rel, line, name in rows:
        print(f"{lines} {rel}:{line} {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
