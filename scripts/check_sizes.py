#!/usr/bin/env python3
"""Checks the size rules of the Rust sources: no function over 100 lines and no file over
600 lines, in src/ and tests/ (test functions count too).

A function's length is counted from its `fn` line to its closing brace, both included
(doc comments and attributes not counted), on rustfmt's layout: the body closes with a `}`
at the indentation of the `fn` line. Prints every function and file over its limit and
exits with status 1 if there is any, 0 otherwise.

    scripts/check_sizes.py [ROOT]   (ROOT: the repository, by default this script's parent)
"""
import re
import sys
from pathlib import Path

MAX_FUNCTION_LINES = 100
MAX_FILE_LINES = 600
FN = re.compile(r"^(\s*)(pub(\([a-z:]+\))? )?((const|async|unsafe|extern \"C\") )*fn (\w+)")


def long_functions(lines):
    """(length, name, first line number) of each function over the limit."""
    found = []
    for i, line in enumerate(lines):
        m = FN.match(line)
        if not m:
            continue
        indent = m.group(1)
        end = None
        for j in range(i, len(lines)):
            text = lines[j].rstrip()
            if j == i and text.endswith("}") and "{" in text:
                end = j  # one line: `fn f() -> u8 { 1 }`
                break
            if text.endswith(";") and j == i:
                break  # a declaration without a body
            if j > i and text == indent + "}":
                end = j
                break
            if j > i and text.endswith(";") and "{" not in "".join(lines[i:j + 1]):
                break  # a multi-line declaration without a body
        if end is None:
            continue
        length = end - i + 1
        if length > MAX_FUNCTION_LINES:
            found.append((length, m.group(6), i + 1))
    return found


def main():
    root = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent
    files = sorted(p for d in ("src", "tests") for p in (root / d).rglob("*.rs"))
    failures = []
    for path in files:
        lines = path.read_text(encoding="utf-8").split("\n")
        rel = path.relative_to(root)
        count = len(lines) - 1 if lines and lines[-1] == "" else len(lines)
        if count > MAX_FILE_LINES:
            failures.append(f"{rel}: {count} lines (at most {MAX_FILE_LINES})")
        for length, name, at in long_functions(lines):
            failures.append(
                f"{rel}:{at}: fn {name} is {length} lines (at most {MAX_FUNCTION_LINES})"
            )
    for f in failures:
        print(f)
    if failures:
        print(f"check_sizes: {len(failures)} over the limits", file=sys.stderr)
        return 1
    print(f"check_sizes: {len(files)} files, every function and file within the limits")
    return 0


if __name__ == "__main__":
    sys.exit(main())
