"""Formatting and lint are part of the test suite: clang-format (the committed .clang-format) for
the C++ sources and ruff (pyproject.toml's [tool.ruff]) for the Python ones. Both tools come
from the package index with the test extras; the checks are skipped only when a tool is absent.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CPP_DIRS = ("src", "include", "python", "tests/cpp", "examples")


def _tool(name: str) -> str | None:
    here = Path(sys.executable).parent / name  # the venv's own copy first
    return str(here) if here.exists() else shutil.which(name)


def test_cpp_sources_are_clang_formatted():
    cf = _tool("clang-format")
    if cf is None:
        pytest.skip("clang-format not installed (it is in the test extras)")
    files = sorted(
        str(p) for d in CPP_DIRS for ext in ("*.h", "*.cc") for p in (ROOT / d).rglob(ext)
    )
    assert files
    r = subprocess.run(
        [cf, "--style=file", "--dry-run", "--Werror", *files],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr[-4000:]


def test_python_sources_pass_ruff():
    ruff = _tool("ruff")
    if ruff is None:
        pytest.skip("ruff not installed (it is in the test extras)")
    r = subprocess.run(
        [ruff, "check", "--no-cache", "python", "bench", "tests"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-4000:]


def test_python_sources_are_ruff_formatted():
    ruff = _tool("ruff")
    if ruff is None:
        pytest.skip("ruff not installed (it is in the test extras)")
    r = subprocess.run(
        [ruff, "format", "--check", "--no-cache", "."], cwd=ROOT, capture_output=True, text=True
    )
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-4000:]


# No function over 80 lines: the C++ bodies (src/, include/, python/bindings/) from the line of
# the signature to the closing brace, and the Python functions (python/sospnp/) in code lines,
# the docstring left out.
MAX_FUNCTION_LINES = 80
_CPP_LENGTH_DIRS = ("src", "include", "python/bindings")
_SCOPE = re.compile(
    r"^(?:(?:typedef|static|inline)\s+)*(?:class|struct|union|enum|namespace)\b"
    r"|^extern\s+\"C"
)


def _strip_cpp(text: str) -> str:
    """`text` with comments, string and character literals and preprocessor lines blanked
    (newlines kept, so line numbers stay)."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        line_start = text.rfind("\n", 0, i) + 1
        if text.startswith("//", i) or (c == "#" and text[line_start:i].strip() == ""):
            j = i
            while True:  # a preprocessor line may go on after a backslash
                j = text.find("\n", j)
                if j < 0 or c != "#" or text[j - 1] != "\\":
                    break
                j += 1
            j = n if j < 0 else j
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
        elif c in "\"'" and not (c == "'" and i > 0 and text[i - 1].isalnum()):  # 1'000 digit marks
            j = i + 1
            while j < n and text[j] != c:
                j += 2 if text[j] == "\\" else 1
            out.append(c + " " * (j - i - 1) + c)
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def _drop_template_prefix(header: str) -> str:
    while header.startswith("template"):
        i, depth = header.find("<"), 0
        if i < 0:
            return header
        for j in range(i, len(header)):
            depth += {"<": 1, ">": -1}.get(header[j], 0)
            if depth == 0:
                header = header[j + 1 :].lstrip()
                break
        else:
            return header
    return header


def cpp_function_lengths(text: str) -> list[tuple[int, int, str]]:
    """(first line, number of lines, signature) of every function body at namespace or class
    scope of the C++ `text` (lambdas at namespace scope included; those inside a function count
    towards it). A brace opens a function when the text since the last ; { or } has a ( and is
    no class, struct, union, enum or namespace head."""
    code = _strip_cpp(text)
    found, stack, start = [], [], 0  # stack: "scope", "func" or "init", each with its start
    for i, c in enumerate(code):
        if c in ";{}":
            head = re.sub(r"^\s*(?:(?:public|private|protected)\s*:\s*)*", "", code[start:i])
            head_at = start + len(code[start:i]) - len(code[start:i].lstrip())
            head_at += len(code[head_at:i]) - len(head.lstrip()) if head.strip() else 0
            if c == "{":
                inside = any(kind != "scope" for kind, _ in stack)
                h = _drop_template_prefix(head.strip())
                if inside:
                    kind = "init"
                elif _SCOPE.match(h):
                    kind = "scope"
                else:
                    kind = "func" if "(" in h else "init"
                stack.append((kind, head_at if head.strip() else i))
            elif c == "}" and stack:
                kind, at = stack.pop()
                if kind == "func":
                    first = code.count("\n", 0, at) + 1
                    last = code.count("\n", 0, i) + 1
                    sig = " ".join(code[at : code.find("{", at)].split())[:90]
                    found.append((first, last - first + 1, sig))
            start = i + 1
    return found


def python_function_lengths(source: str) -> list[tuple[int, int, str]]:
    """(first line, code lines, name) of every function of the Python `source`: lines holding
    code from the def to its end, the docstring, blank lines and comments left out."""
    import ast
    import io
    import tokenize

    code_lines = set()
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type not in (
            tokenize.COMMENT,
            tokenize.NL,
            tokenize.NEWLINE,
            tokenize.INDENT,
            tokenize.DEDENT,
            tokenize.ENDMARKER,
        ):
            code_lines.update(range(tok.start[0], tok.end[0] + 1))
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            lines = set(range(node.lineno, node.end_lineno + 1)) & code_lines
            body0 = node.body[0]
            if (
                isinstance(body0, ast.Expr)
                and isinstance(body0.value, ast.Constant)
                and isinstance(body0.value.value, str)
            ):
                lines -= set(range(body0.lineno, body0.end_lineno + 1))
            found.append((node.lineno, len(lines), node.name))
    return found


def long_functions(limit: int = MAX_FUNCTION_LINES) -> list[str]:
    bad = []
    for d in _CPP_LENGTH_DIRS:
        for p in sorted((ROOT / d).rglob("*")):
            if p.suffix in (".h", ".cc"):
                for line, n, sig in cpp_function_lengths(p.read_text()):
                    if n > limit:
                        bad.append(f"{p.relative_to(ROOT)}:{line}: {n} lines: {sig}")
    for p in sorted((ROOT / "python" / "sospnp").rglob("*.py")):
        for line, n, name in python_function_lengths(p.read_text()):
            if n > limit:
                bad.append(f"{p.relative_to(ROOT)}:{line}: {n} code lines: {name}")
    return bad


def test_no_function_over_80_lines():
    bad = long_functions()
    assert not bad, "\n".join(bad)


def test_the_length_check_can_fail():
    body = "\n".join(f"  x += {k};" for k in range(85))
    cpp = (
        "namespace a {\ntemplate <class T>\nstruct S {\n  int f(int x) const {\n"
        + body
        + "\n    return x;\n  }\n  int g() { return 1; }\n};\nconst auto h = [](int y) {\n"
        + body.replace("x", "y")
        + "\n  return y;\n};\n}  // namespace a\n"
    )
    got = [(line, n) for line, n, _ in cpp_function_lengths(cpp)]
    assert got == [(4, 88), (92, 1), (94, 88)], got
    py = (
        'def f(x):\n    """Doc\n    string."""\n    # note\n\n'
        + "\n".join(f"    x += {k}" for k in range(85))
        + "\n    return x\n"
    )
    assert python_function_lengths(py) == [(1, 87, "f")]
