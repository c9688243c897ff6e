"""The portable path uses no GNU C extension and no intrinsic in our own sources.

Every file under src/ is preprocessed by g++ with SOSPNP_PORTABLE defined (what a build with
SOSPNP_PORTABLE=ON, or a compiler without GNU C, compiles); of the output, the lines that come from
src/ and include/ (by the preprocessor's line markers) must not use GNU C extensions or x86
intrinsics. Pragmas are allowed (a compiler ignores the ones it does not know)."""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = re.compile(
    r"__attribute__|__builtin_|vector_size|__m128|__m256|__m512|_mm\d*_|__mmask|"
    r"__asm__|\basm\b|__typeof__|__extension__|__int128|__label__"
)
MARKER = re.compile(r'^# (\d+) "([^"]+)"')


def own_lines(text: str):
    """(file, line number, line) for the preprocessed lines that come from src/ or include/."""
    own, rel, lineno = {}, None, 0
    for line in text.splitlines():
        m = MARKER.match(line)
        if m:
            lineno, name = int(m.group(1)), m.group(2)
            if name not in own:  # resolved once per file, not once per line
                path = Path(name).resolve() if not name.startswith("<") else None
                mine = path is not None and (
                    ROOT / "src" in path.parents or ROOT / "include" in path.parents
                )
                own[name] = path.relative_to(ROOT) if mine else None
            rel = own[name]
            continue
        if rel is not None:
            yield rel, lineno, line
        lineno += 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--eigen", required=True, help="Eigen's include directory")
    ap.add_argument("--cxx", default="g++")
    args = ap.parse_args()
    sources = sorted((ROOT / "src").rglob("*.cc"))
    bad: list[str] = []
    for src in sources:
        pre = subprocess.run(
            [
                args.cxx,
                "-std=c++17",
                "-E",
                "-DSOSPNP_PORTABLE",
                f"-I{ROOT / 'src'}",
                f"-I{ROOT / 'include'}",
                f"-isystem{args.eigen}",
                str(src),
            ],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        for rel, no, line in own_lines(pre):
            if line.lstrip().startswith("#pragma"):
                continue
            if FORBIDDEN.search(line):
                bad.append(f"{rel}:{no}: {line.strip()[:120]}")
    for b in sorted(set(bad)):
        print(b)
    print(
        f"portable lint: {len(sources)} sources preprocessed with SOSPNP_PORTABLE, "
        f"{len(set(bad))} lines with a GNU extension or intrinsic"
    )
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
