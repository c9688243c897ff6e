"""README.md's examples and the docs pages' marked examples, run as written, so they cannot
drift from the code.

* Every fenced ```python block of README.md runs, in order, in one fresh namespace (each block
  is complete: a user can paste it as it stands), in a temporary folder, in a fresh
  interpreter; a failure names the README line.
* mypy checks the same blocks (one module per page), and the docs pages' marked ones: the
  examples type-check against the shipped stubs.
* Every fenced ```sh / ```bash / ```console block of README.md runs from the repository root
  (``sospnp`` and ``python`` are this interpreter), line by line under ``set -eu``.
* A block right after a line ``<!-- no-test -->`` is neither run nor type-checked: use it
  sparingly, for what cannot run here (installing, the full suite) and say in the text where
  else it is exercised. Other fences (cpp, text, ...) and indented blocks are not code to run.
* In the docs pages (docs/*.md) a ```python block right after a line ``<!-- run -->`` is an
  example: the marked blocks of one page run in order in one namespace (like the README's), in
  a temporary folder. Unmarked blocks there are reference snippets, not run.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
NO_TEST = "<!-- no-test -->"
RUN = "<!-- run -->"
PY_LANGS = {"python", "py"}
SH_LANGS = {"sh", "bash", "shell", "console"}


@dataclass
class Block:
    lang: str
    line: int  # README line of the first code line
    code: str
    no_test: bool
    run: bool = False  # marked <!-- run --> (the docs pages' examples)


def readme_blocks(text: str | None = None) -> list[Block]:
    """Every fenced block of README.md (``` or ~~~), with the mark (no-test, run) before it."""
    lines = (README.read_text() if text is None else text).splitlines()
    blocks, i = [], 0
    while i < len(lines):
        m = re.match(r"^(\s*)(```+|~~~+)\s*([\w+-]*)", lines[i])
        if not m:
            i += 1
            continue
        indent, fence, lang = m.group(1), m.group(2), m.group(3).lower()
        k = i - 1
        while k >= 0 and not lines[k].strip():
            k -= 1
        no_test = k >= 0 and lines[k].strip() == NO_TEST
        run = k >= 0 and lines[k].strip() == RUN
        j = i + 1
        while j < len(lines) and not lines[j].strip().startswith(fence):
            j += 1
        body = [ln[len(indent) :] if ln.startswith(indent) else ln for ln in lines[i + 1 : j]]
        blocks.append(Block(lang, i + 2, "\n".join(body) + "\n", no_test, run))
        i = j + 1
    return blocks


def _python_blocks() -> list[Block]:
    return [b for b in readme_blocks() if b.lang in PY_LANGS and not b.no_test]


def _shell_blocks() -> list[tuple[str, Block]]:
    """README.md's unmarked shell blocks and the docs pages' marked (<!-- run -->) ones."""
    out = [("README.md", b) for b in readme_blocks() if b.lang in SH_LANGS and not b.no_test]
    for page in sorted(DOCS.glob("*.md")):
        out += [
            (f"docs/{page.name}", b)
            for b in readme_blocks(page.read_text())
            if b.lang in SH_LANGS and b.run
        ]
    return out


def docs_examples() -> dict[str, list[Block]]:
    """The marked (<!-- run -->) ```python blocks of each docs page, by page name."""
    out = {}
    for page in sorted(DOCS.glob("*.md")):
        blocks = [b for b in readme_blocks(page.read_text()) if b.lang in PY_LANGS and b.run]
        if blocks:
            out[page.name] = blocks
    return out


def test_block_parser_and_no_test_mark():
    text = textwrap.dedent("""\
        intro
        ```python
        a = 1
        ```
        <!-- no-test -->

        ```sh
        pip install .
        ```
        - item:
          ```python
          b = 2
          ```
        <!-- run -->
        ```python
        c = 3
        ```
        """)
    got = readme_blocks(text)
    assert [(b.lang, b.line, b.code, b.no_test, b.run) for b in got] == [
        ("python", 3, "a = 1\n", False, False),
        ("sh", 8, "pip install .\n", True, False),
        ("python", 12, "b = 2\n", False, False),
        ("python", 16, "c = 3\n", False, True),
    ]


def test_readme_has_examples_and_few_exemptions():
    blocks = readme_blocks()
    py = [b for b in blocks if b.lang in PY_LANGS]
    assert len(py) >= 3 and _python_blocks(), "README.md: no ```python examples found"
    exempt = [b.line for b in blocks if b.no_test and b.lang in PY_LANGS | SH_LANGS]
    assert len(exempt) <= max(3, len(blocks) // 4), f"too many no-test blocks: lines {exempt}"


RUNNER = r"""
import sys, json, traceback


def main():
    ns = {{"__name__": "__example__"}}
    blocks = json.loads(open("blocks.json").read())
    for b in blocks:
        code = compile("\n" * (b["line"] - 1) + b["code"], {page!r}, "exec")
        try:
            exec(code, ns)
        except BaseException:
            print("BLOCK-FAILED line", b["line"], file=sys.stderr)
            traceback.print_exc()
            sys.exit(1)
        print("BLOCK-OK", b["line"], flush=True)
    for v in list(ns.values()):  # close Dask clients (and their LocalClusters)
        if type(v).__name__ == "Client" and hasattr(v, "close"):
            cluster = getattr(v, "cluster", None)
            v.close()
            if cluster is not None:
                cluster.close()


if __name__ == "__main__":  # Dask's worker processes import this file again
    main()
"""


def _run_blocks(blocks: list[Block], page: str, folder: Path) -> None:
    """Run the blocks in order in one namespace, in a fresh interpreter, in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "blocks.json").write_text(json.dumps([b.__dict__ for b in blocks]))
    script = folder / "run_examples.py"
    script.write_text(RUNNER.format(page=page))
    p = subprocess.run(
        [sys.executable, str(script)], cwd=folder, capture_output=True, text=True, timeout=900
    )
    assert p.returncode == 0, f"an example of {page} failed:\n{p.stderr[-6000:]}"
    assert p.stdout.count("BLOCK-OK") == len(blocks)


def test_readme_python_examples_run(tmp_path):
    pytest.importorskip("sospnp")
    pytest.importorskip("cv2")
    _run_blocks(_python_blocks(), "README.md", tmp_path)


def test_docs_have_examples():
    pages = docs_examples()
    assert {"python.md", "quartic.md", "rigs.md"} <= set(pages), sorted(pages)


@pytest.mark.parametrize("page", sorted(docs_examples()))
def test_docs_python_examples_run(page, tmp_path):
    pytest.importorskip("sospnp")
    blocks = docs_examples()[page]
    for mod in _optional_imports(blocks):
        pytest.importorskip(mod)
    _run_blocks(blocks, f"docs/{page}", tmp_path)


OPTIONAL = {"cv2", "pandas", "pyarrow", "dask", "distributed", "pycolmap", "matplotlib", "poselib"}


def _optional_imports(blocks: list[Block]) -> list[str]:
    """The optional packages the blocks import (their tests skip without them)."""
    found = set()
    for b in blocks:
        for m in re.finditer(r"^\s*(?:import|from)\s+([\w.]+)", b.code, flags=re.M):
            if m.group(1).split(".")[0] in OPTIONAL:
                found.add(m.group(1))
    if "dask.dataframe" in found or "dask" in found:
        found |= {"pyarrow", "pandas"}  # read_parquet / to_parquet
    return sorted(found)


def test_python_examples_typecheck(tmp_path):
    """mypy over each page's examples (the README's blocks, a docs page's marked ones), one
    module per page, the blocks in order as they run; one mypy run for all pages."""
    pytest.importorskip("mypy")
    pytest.importorskip("sospnp")
    pages = {
        "README.md": _python_blocks(),
        **{f"docs/{page}": blocks for page, blocks in docs_examples().items()},
    }
    modules = {}
    for k, (page, blocks) in enumerate(pages.items()):
        src: list[str] = []
        for b in blocks:
            src += [f"# --- line {b.line}", b.code]
        mod = tmp_path / f"page_examples_{k}.py"
        mod.write_text("\n".join(src))
        modules[mod.name] = (page, mod)
    cfg = tmp_path / "mypy.ini"
    cfg.write_text(
        textwrap.dedent("""\
        [mypy]
        warn_unused_ignores = False
        # the blocks are separate examples: a later one may reuse a name (res) for another type
        allow_redefinition = True
        [mypy-dask.*,distributed.*,pandas.*,pyarrow.*,cv2.*,poselib.*,matplotlib.*]
        ignore_missing_imports = True
        """)
    )
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "mypy",
            "--config-file",
            str(cfg),
            "--cache-dir",
            str(tmp_path / "cache"),
            "--no-error-summary",
            "--show-error-codes",
            *(str(m) for _, m in modules.values()),
        ],
        capture_output=True,
        text=True,
        timeout=900,
        cwd=tmp_path,
    )

    def where(name: str, n: int) -> str:  # a module's line -> the page's line
        page, mod = modules[name]
        starts = [
            (k + 1, int(m.group(1)))
            for k, ln in enumerate(mod.read_text().splitlines())
            if (m := re.match(r"# --- line (\d+)", ln))
        ]
        best = [(k, r) for k, r in starts if k < n]
        if not best:
            return f"{page}: line {n}"
        k, r = best[-1]
        return f"{page}:{r + n - k - 1}"

    errors = [
        re.sub(
            r"^.*?(page_examples_\d+\.py):(\d+)", lambda m: where(m.group(1), int(m.group(2))), ln
        )
        for ln in p.stdout.splitlines()
        if "page_examples_" in ln
    ]
    assert p.returncode == 0, "mypy on the pages' examples:\n" + "\n".join(
        errors or [p.stdout[-4000:], p.stderr[-2000:]]
    )


def _shell(line: str) -> str:
    line = re.sub(
        r"(^|&&\s*|\|\s*|;\s*)sospnp\s", lambda m: f"{m.group(1)}{sys.executable} -m sospnp ", line
    )
    return re.sub(
        r"(^|&&\s*|\|\s*|;\s*)python3?\s", lambda m: f"{m.group(1)}{sys.executable} ", line
    )


@pytest.mark.parametrize(
    "page,block", _shell_blocks(), ids=lambda x: x if isinstance(x, str) else f"line{x.line}"
)
def test_shell_examples_run(page, block):
    pytest.importorskip("sospnp")
    cmds = [
        _shell(ln)
        for ln in block.code.splitlines()
        if ln.strip() and not ln.lstrip().startswith("#")
    ]
    script = "set -eu\n" + "\n".join(cmds) + "\n"  # a pipe into head: its status
    p = subprocess.run(
        ["bash", "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert p.returncode == 0, (
        f"{page} line {block.line}: {block.code}\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
    )


def test_ci_runs_the_readme_install_and_test_commands():
    """.ci/run runs the README's quick start and test command (the no-test ```sh blocks of
    "Quick start") line for line, so the two cannot drift apart."""
    text = README.read_text()
    quick = text[text.index("## Quick start") :]
    quick = quick[: quick.index("\n## ", 5)]
    lines = [
        ln.strip()
        for b in readme_blocks(quick)
        if b.lang in SH_LANGS
        for ln in b.code.splitlines()
        if ln.strip() and not ln.strip().startswith("#")
    ]
    assert any(re.search(r"pytest( -\S+( \w+)?)* tests$", ln) for ln in lines)
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    for ln in lines:
        assert ln in ci, f".ci/run lacks the README's command: {ln}"


def test_ci_stops_when_the_left_side_of_an_and_list_fails():
    """`set -e` does not stop at a failing command left of `&&`: .ci/run checks the status after
    each README line that has one, so a failed install cannot end in a green run. Checked by
    running each such line with its check in bash, the left side replaced by `false`."""
    lines = (ROOT / ".ci" / "run").read_text().splitlines()
    checked = 0
    for k, ln in enumerate(lines):
        if "&&" not in ln or ln.lstrip().startswith(("#", "status=")):
            continue
        check = lines[k + 1]
        assert "status=$?" in check and "exit" in check, f".ci/run line {k + 1}: {ln}"
        script = f"set -euo pipefail\nfalse && true\n{check}\necho ran-on\n"
        p = subprocess.run(["bash", "-c", script], capture_output=True, text=True)
        assert p.returncode != 0 and "ran-on" not in p.stdout, check
        checked += 1
    assert checked == 2
