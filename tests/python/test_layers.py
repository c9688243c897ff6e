"""The house's layers (docs/architecture.md): a file under src/ includes only its own layer or
lower ones, the public headers include only public headers, and no two source files share a
name for different things."""

from __future__ import annotations

import re
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "src"
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)

# Bottom up; a layer may include its own files and those of the layers below.
LAYERS = ["simd", "linalg", "parallel", "sos", "geometry", "front", "estimation"]


def layer_of_src(path: Path) -> str:
    rel = path.relative_to(SRC)
    return rel.parts[0] if len(rel.parts) > 1 else "front"


def layer_of_include(name: str) -> str | None:
    """Layer of an include path as written in src/ (None: a public header)."""
    if name.startswith("sospnp/"):
        return None
    first = name.split("/")[0]
    return first if "/" in name else "front"


def src_files():
    return sorted(p for p in SRC.rglob("*") if p.suffix in (".h", ".cc"))


def test_layout_has_every_layer():
    found = {layer_of_src(p) for p in src_files()}
    assert found == set(LAYERS), found


def upward_includes(path: Path, text: str) -> list[str]:
    """The includes of `text` (the file `path` under src/) that break the layering."""
    mine = LAYERS.index(layer_of_src(path))
    bad = []
    for name in INCLUDE.findall(text):
        layer = layer_of_include(name)
        if layer is None:
            continue
        if layer not in LAYERS or not (SRC / name).exists():
            bad.append(f"{name}: no such file or layer")
        elif LAYERS.index(layer) > mine:
            bad.append(f"{name} ({layer}) from {LAYERS[mine]}: a lower layer includes a higher one")
    return bad


@pytest.mark.parametrize("path", src_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_upward_include(path):
    assert upward_includes(path, path.read_text()) == []


def test_public_headers_include_only_public_headers():
    for path in sorted((ROOT / "include" / "sospnp").glob("*.h")):
        for name in INCLUDE.findall(path.read_text()):
            assert name.startswith("sospnp/"), f"{path.name} includes private {name!r}"


def test_one_name_per_concept():
    """No two C++ files (src/, include/, python/bindings/) share a file name."""
    seen = defaultdict(list)
    for base in ("src", "include", "python/bindings"):
        for p in (ROOT / base).rglob("*"):
            if p.suffix in (".h", ".cc"):
                seen[p.name].append(str(p.relative_to(ROOT)))
    clashes = {k: v for k, v in seen.items() if len(v) > 1}
    assert not clashes, clashes


def test_the_check_can_fail():
    """A sos/ file including a front-door or geometry header is caught; a lower one is not."""
    path = SRC / "sos" / "relaxation.cc"
    assert len(upward_includes(path, '#include "stages.h"\n#include "geometry/cost.h"\n')) == 2
    assert upward_includes(path, '#include "parallel/thread_pool.h"\n#include "sos/gram.h"\n') == []
    assert upward_includes(path, '#include "sos/no_such_file.h"\n') != []
