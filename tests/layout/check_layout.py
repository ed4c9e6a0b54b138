#!/usr/bin/env python3
"""Checks the layout rules of README "Development" on src/ and drivers/:

- includes run one way, from the programs down to geometry (the ALLOWED table below);
- no file over 600 lines and no function over 80 lines.

Function bodies are found with a small brace scanner (comments, strings and preprocessor lines
removed): a `{` outside any function that follows `)` (optionally const/override/noexcept/...)
opens a function; namespace, class, enum and initialiser braces only nest. Prints every violation
with file:line and exits 1 if there is any.
"""
import pathlib
import re
import sys

ROOT = pathlib.Path(next((a for a in sys.argv[1:] if not a.startswith("--")), ".")).resolve()
MAX_FILE_LINES = 600
MAX_FUNCTION_LINES = 80

# folder -> folders its files may include (its own is always allowed).
BELOW = {
    "geometry": set(),
    "io": {"geometry"},
    "vision": {"geometry", "io"},
    "sim": {"geometry", "io", "vision"},
    "calibration": {"geometry", "io", "vision"},
    "cell": {"geometry", "io", "vision", "calibration"},
    "modbus": {"geometry", "io", "vision", "calibration", "cell"},
    "camera": {"geometry", "io", "vision", "sim"},
    "service": {"geometry", "io", "vision", "sim", "calibration", "cell", "camera", "modbus"},
    # replay and records read pickcelld's configuration and records with the service's code; the
    # devices stay out of reach (no camera/ or modbus/ include).
    "cli": {"geometry", "io", "vision", "sim", "calibration", "cell", "service"},
    "app": {"geometry", "io", "vision", "sim", "calibration", "cell", "camera", "modbus",
            "service", "cli"},
}

INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)


def folder_of(path):
    rel = path.relative_to(ROOT).parts
    return rel[1] if len(rel) > 2 else None


def strip_code(text):
    """Blanks comments, string/char literals and preprocessor lines, keeping line breaks."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i) or (c == "#" and (i == 0 or text[i - 1] == "\n")):
            j = text.find("\n", i)
            j = n if j < 0 else j
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append("\n" * text.count("\n", i, j))
            i = j
        elif text.startswith('R"', i):
            m = re.match(r'R"([^(]*)\(', text[i:])
            end = text.find(")" + m.group(1) + '"', i)
            out.append('""' + "\n" * text.count("\n", i, end))
            i = end + len(m.group(1)) + 2
        elif c in "\"'":
            j = i + 1
            while j < n and text[j] != c:
                j += 2 if text[j] == "\\" else 1
            out.append(c + c)
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


FUNCTION_TAIL = re.compile(r"\)\s*(const|override|final|noexcept|mutable|\s|->\s*[\w:<>,\s*&]+)*$")


def long_functions(path):
    code = strip_code(path.read_text())
    depth, function_depth, start_line, line = 0, None, 0, 1
    for i, c in enumerate(code):
        if c == "\n":
            line += 1
        elif c == "{":
            if function_depth is None and FUNCTION_TAIL.search(code[max(0, i - 300):i]):
                function_depth, start_line = depth, line
            depth += 1
        elif c == "}":
            depth -= 1
            if function_depth is not None and depth == function_depth:
                length = line - start_line + 1
                if length > MAX_FUNCTION_LINES:
                    yield start_line, length
                function_depth = None


def main():
    problems = []
    files = [p for d in ("src", "drivers") for p in (ROOT / d).rglob("*") if
             p.suffix in (".cpp", ".hpp")]
    for path in sorted(files):
        rel = path.relative_to(ROOT)
        folder = folder_of(path)
        text = path.read_text()
        lines = text.count("\n")
        if lines > MAX_FILE_LINES:
            problems.append(f"{rel}: {lines} lines (at most {MAX_FILE_LINES})")
        for start, length in long_functions(path):
            problems.append(f"{rel}:{start}: function of {length} lines (at most "
                            f"{MAX_FUNCTION_LINES})")
        if folder not in BELOW:
            problems.append(f"{rel}: folder '{folder}' is not in the layout table")
            continue
        for m in INCLUDE.finditer(text):
            target = m.group(1)
            line = text.count("\n", 0, m.start()) + 1
            top = target.split("/")[0] if "/" in target else folder
            if top != folder and top not in BELOW[folder]:
                problems.append(f"{rel}:{line}: includes \"{target}\"; {folder}/ may include "
                                f"only {', '.join(sorted(BELOW[folder] | {folder}))}")
    # The ASan build (CI stage 2) compiles tests/cell and tests/drivers with GCC 12, which rejects
    # <regex> there (-Wmaybe-uninitialized inside libstdc++ under -Werror).
    for d in ("cell", "drivers"):
        for path in sorted((ROOT / "tests" / d).rglob("*")):
            if path.suffix not in (".cpp", ".hpp"):
                continue
            text = path.read_text()
            m = re.search(r"^\s*#\s*include\s*<regex>", text, re.M)
            if m:
                line = text.count("\n", 0, m.start()) + 1
                problems.append(f"{path.relative_to(ROOT)}:{line}: includes <regex>, which the "
                                "ASan build of tests/cell and tests/drivers (GCC 12) rejects")
    for p in problems:
        print(p)
    print(f"layout: {len(files)} files checked, {len(problems)} problem(s)")
    return 1 if problems else 0


def self_test():
    """The checker must see a wrong-way include, a long function and a long file."""
    import tempfile
    global ROOT
    with tempfile.TemporaryDirectory() as tmp:
        ROOT = pathlib.Path(tmp)
        (ROOT / "src" / "geometry").mkdir(parents=True)
        body = "\n".join(f"  x += {i};" for i in range(85))
        (ROOT / "src" / "geometry" / "bad.cpp").write_text(
            '#include "vision/detector.hpp"\n'
            "namespace a {\nstruct S { int f() const { return 1; } };\n"
            "int g(int x) {\n  if (x) {\n" + body + "\n  }\n  return x;\n}\n}\n" +
            "// filler\n" * 520)
        (ROOT / "tests" / "drivers").mkdir(parents=True)
        (ROOT / "tests" / "drivers" / "t.cpp").write_text("#include <vector>\n#include <regex>\n")
        found = []
        import io, contextlib
        with contextlib.redirect_stdout(io.StringIO()) as out:
            code = main()
        found = out.getvalue()
    expected = ["includes \"vision/detector.hpp\"", "bad.cpp:4: function of 90 lines",
                "614 lines", "t.cpp:2: includes <regex>"]
    missing = [e for e in expected if e not in found]
    if code != 1 or missing or found.count("function of") != 1:
        print("self-test failed; output was:\n" + found)
        return 1
    print("layout self-test: wrong-way include, long function, long file and <regex> detected")
    return 0


if __name__ == "__main__":
    sys.exit(self_test() if "--self-test" in sys.argv else main())
