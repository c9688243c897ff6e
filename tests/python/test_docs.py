"""The documentation stays true to the repository: no citation of files users do not have,
docs/architecture.md lists every source file, every relative link resolves, the README stays a
landing page, the MkDocs site builds with warnings as errors, and mypy runs on the package."""

from __future__ import annotations

import importlib.util
import itertools
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
THIS = Path(__file__).resolve()
TEXT_SUFFIXES = {
    ".h",
    ".cc",
    ".cpp",
    ".py",
    ".pyi",
    ".md",
    ".txt",
    ".toml",
    ".yml",
    ".yaml",
    ".cmake",
    ".json",
    ".in",
}


def _files(*tops: str) -> list[Path]:
    out = []
    for top in tops:
        p = ROOT / top
        if p.is_file():
            out.append(p)
        elif p.is_dir():
            out += [
                f
                for f in p.rglob("*")
                if f.is_file()
                and f.suffix in TEXT_SUFFIXES
                and "__pycache__" not in f.parts
                and f.resolve() != THIS
            ]
    return sorted(out)


# The product: what users get (code, benchmarks, docs). Tests may read ../shared (data copies,
# conftest.py), but cite no notes either.
PRODUCT = (
    "src",
    "include",
    "python",
    "bench",
    "examples",
    "docs",
    "README.md",
    "mkdocs.yml",
    "CMakeLists.txt",
    "cmake",
    "pyproject.toml",
)
NOTES = re.compile(r"\bNOTES(\.md)?\b")
SHARED = re.compile(r"\.\./shared\b|/work/shared\b")


def test_nothing_cites_the_notes_or_shared():
    bad = []
    for f in _files(*PRODUCT, "tests"):
        text = f.read_text(errors="replace")
        for k, line in enumerate(text.splitlines(), 1):
            if NOTES.search(line) or (
                SHARED.search(line) and "tests" not in f.relative_to(ROOT).parts[:1]
            ):
                bad.append(f"{f.relative_to(ROOT)}:{k}: {line.strip()[:100]}")
    assert not bad, (
        "cite docs/<page>.md instead (users have no NOTES.md or ../shared):\n" + "\n".join(bad)
    )


def _expand(span: str) -> list[str]:
    """`src/sos/gram.{h,cc}` -> ['src/sos/gram.h', 'src/sos/gram.cc'] (one brace group)."""
    m = re.search(r"\{([^{}]+)\}", span)
    if not m:
        return [span]
    return [span[: m.start()] + alt + span[m.end() :] for alt in m.group(1).split(",")]


def architecture_paths(text: str) -> set[str]:
    spans = re.findall(r"`([^`\s]+)`", text)
    return set(itertools.chain.from_iterable(_expand(s) for s in spans))


def test_expand_braces():
    assert architecture_paths("`src/a.{h,cc}` and `include/x/y.h`") == {
        "src/a.h",
        "src/a.cc",
        "include/x/y.h",
    }


def test_architecture_lists_every_source_file():
    listed = architecture_paths((DOCS / "architecture.md").read_text())
    files = [
        f.relative_to(ROOT).as_posix()
        for f in _files("src", "include")
        if f.suffix in (".h", ".cc", ".cpp")
    ]
    missing = [f for f in files if f not in listed]
    assert not missing, "docs/architecture.md does not list: " + ", ".join(missing)
    stale = sorted(
        p
        for p in listed
        if p.startswith(("src/", "include/"))
        and "*" not in p
        and not p.endswith("/")
        and not (ROOT / p).exists()
    )
    assert not stale, "docs/architecture.md lists files that do not exist: " + ", ".join(stale)


LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)")


def _code_free(text: str) -> str:
    """The text without fenced blocks and code spans (links there are not links)."""
    text = re.sub(r"^(```|~~~).*?^\1", "", text, flags=re.S | re.M)
    return re.sub(r"`[^`\n]*`", "", text)


def broken_links(page: Path) -> list[str]:
    bad = []
    for m in LINK.finditer(_code_free(page.read_text())):
        target = m.group(1) or m.group(2)
        if re.match(r"^[a-z]+:", target) or target.startswith("#"):
            continue
        path = target.split("#")[0]
        if path and not (page.parent / path).exists():
            bad.append(f"{page.relative_to(ROOT)}: {target}")
    return bad


def test_broken_links_found():
    assert broken_links(ROOT / "README.md") == []
    fake = ROOT / "build" / "test_docs_fake.md"
    fake.parent.mkdir(exist_ok=True)
    fake.write_text("[a](nope.md) [b](https://x.org) `[c](nope.md)` [d](test_docs_fake.md#x)")
    try:
        assert broken_links(fake) == ["build/test_docs_fake.md: nope.md"]
    finally:
        fake.unlink()


@pytest.mark.parametrize(
    "page",
    [
        "README.md",
        "bench/README.md",
        "examples/cpp/README.md",
        *sorted(f"docs/{p.name}" for p in DOCS.glob("*.md")),
    ],
)
def test_links_resolve(page):
    if not (ROOT / page).exists():
        pytest.skip(f"{page} not in this checkout")
    assert broken_links(ROOT / page) == []


def test_readme_is_a_landing_page():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 300, f"README.md has {len(lines)} lines: move reference to docs/"


def test_mkdocs_nav_lists_every_page():
    """Every docs page is in mkdocs.yml's nav, and the nav names only pages that exist."""
    text = (ROOT / "mkdocs.yml").read_text()
    nav = text[text.index("\nnav:") :]
    nav = nav[: re.search(r"\n\S", nav[1:]).start() + 1]
    named = set(re.findall(r"([\w./-]+\.md)\s*$", nav, flags=re.M))
    pages = {p.name for p in DOCS.glob("*.md")}
    assert named <= pages, f"in the nav but missing: {sorted(named - pages)}"
    assert pages <= named, f"not in the nav: {sorted(pages - named)}"


def test_mkdocs_build_strict(tmp_path):
    for mod in ("mkdocs", "mkdocstrings", "mkdocstrings_handlers.python"):
        if importlib.util.find_spec(mod.split(".")[0]) is None:
            pytest.skip(f"{mod} is not installed (pip install '.[docs]')")
    pytest.importorskip("sospnp")  # the API page imports the installed package
    p = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-6000:]
    api = (tmp_path / "site" / "api.html").read_text()
    for name in ("sospnp.solve_pnp", "sospnp.PnPResult", "sospnp.cv.solvePnP"):
        assert f'id="{name}"' in api, f"the API page lacks {name}"


# mypy on the installed package (not the source tree, so that the generated _core.pyi stubs
# are checked against their callers), with pyproject's [tool.mypy]: 0 errors.
def test_mypy_on_the_installed_package(tmp_path):
    pytest.importorskip("mypy")
    sospnp = pytest.importorskip("sospnp")
    installed = Path(sospnp.__file__).resolve().parent
    assert ROOT / "python" not in installed.parents  # the installed copy, not the tree
    if shutil.which("mypy") is None and importlib.util.find_spec("mypy") is None:
        pytest.skip("mypy is not installed")
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "mypy",
            "--config-file",
            str(ROOT / "pyproject.toml"),
            "--cache-dir",
            str(tmp_path / "cache"),
            "-p",
            "sospnp",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert p.returncode == 0, p.stdout[-6000:] + p.stderr[-2000:]
