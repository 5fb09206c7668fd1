#!/usr/bin/env python3
"""Lists the C++ functions of the given folders by length, longest first.

    scripts/function_lengths.py [--max N] [--top K] DIR_OR_FILE...

A function's length is its lines from the first line of its declaration to
its closing brace. Definitions are found by brace matching on the source with
comments, strings and character literals blanked: a `{` at namespace or class
scope that follows a `)` (with const, noexcept, override, a trailing return
type or a constructor's initialiser list between) opens a function body;
lambdas and local classes count towards the function that holds them.
With --max N the exit status is 1 when any function is longer than N lines
(scripts/test.sh runs it over calib/, solvers/ and pipeline/ with 150).
"""
import argparse
import os
import re
import sys

SCOPE_WORDS = re.compile(r"\b(namespace|class|struct|union|enum)\b")
CONTROL = re.compile(r"\b(if|for|while|switch|catch|do|else|try)\s*$")


def blank(text):
    """Comments, string and character literals replaced by spaces (newlines kept)."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == 'R' and text.startswith('R"', i):
            m = re.match(r'R"([^(]*)\(', text[i:])
            end = text.find(")" + m.group(1) + '"', i) if m else -1
            j = n if end < 0 else end + len(m.group(1)) + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c in "\"'":
            j = i + 1
            while j < n and text[j] != c:
                j += 2 if text[j] == "\\" else 1
            j = min(n, j + 1)
            # A digit separator (1'000) is not a literal.
            if c == "'" and i > 0 and text[i - 1].isalnum() and j - i > 3:
                out.append(c)
                i += 1
                continue
            out.append(c + " " * (j - i - 2) + c if j - i >= 2 else c)
            i = j
        else:
            out.append(c)
            i += 1
    return "".join(out)


def functions(path):
    with open(path, encoding="utf-8", errors="replace") as f:
        text = blank(f.read())
    results = []
    stack = []  # kinds of the open braces: "scope", "function", "other"
    start = 0  # index after the last ; { } at the current level
    line_of = [0] * (len(text) + 1)
    line = 1
    for i, c in enumerate(text):
        line_of[i] = line
        if c == "\n":
            line += 1
    func_start = None
    for i, c in enumerate(text):
        if c == "{":
            head = text[start:i]
            in_function = "function" in stack
            kind = "other"
            if not in_function:
                stripped = head.strip()
                if SCOPE_WORDS.search(stripped) and "(" not in stripped.split(
                        SCOPE_WORDS.search(stripped).group(0))[0]:
                    kind = "scope"
                elif stripped.startswith("extern") and '"' in stripped:
                    kind = "scope"
                elif ")" in stripped and not CONTROL.search(
                        stripped.split(")")[0].split("(")[0]) and not re.search(
                            r"=\s*$", stripped) and not re.search(r"\]\s*\(",
                                                                  stripped):
                    kind = "function"
                    name = re.search(r"([~\w:<>]+)\s*\(", stripped)
                    first = start + len(head) - len(head.lstrip())
                    func_start = (line_of[first], name.group(1) if name else "?")
            stack.append(kind)
            start = i + 1
        elif c == "}":
            kind = stack.pop() if stack else "other"
            if kind == "function" and func_start is not None:
                first_line, name = func_start
                results.append((line_of[i] - first_line + 1, name, first_line))
                func_start = None
            start = i + 1
        elif c == ";":
            start = i + 1
        elif c == ":" and stack and stack[-1] == "scope":
            # public: / private: / case labels at class scope.
            if re.search(r"\b(public|private|protected)\s*$", text[start:i]):
                start = i + 1
    return results


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("paths", nargs="+")
    parser.add_argument("--max", type=int, default=0,
                        help="exit 1 when a function is longer than this")
    parser.add_argument("--top", type=int, default=10,
                        help="how many of the longest to print (0: all)")
    parser.add_argument("--tests", action="store_true",
                        help="include *_test.cc files")
    args = parser.parse_args()
    files = []
    for p in args.paths:
        if os.path.isdir(p):
            for root, _, names in os.walk(p):
                files += [os.path.join(root, n) for n in names
                          if n.endswith((".cc", ".h"))]
        else:
            files.append(p)
    rows = []
    for f in sorted(files):
        if not args.tests and f.endswith("_test.cc"):
            continue
        rows += [(n, name, f, line) for n, name, line in functions(f)]
    rows.sort(key=lambda r: -r[0])
    shown = rows if args.top == 0 else rows[:args.top]
    for n, name, f, line in shown:
        print(f"{n:5d}  {f}:{line}  {name}")
    if args.max:
        over = [r for r in rows if r[0] > args.max]
        if over:
            print(f"{len(over)} function(s) longer than {args.max} lines",
                  file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
