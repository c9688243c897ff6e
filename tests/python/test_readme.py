"""README.md's examples, run as written, so they cannot drift from the code.

* Every fenced ```python block runs, in order, in one namespace that starts from
  ``readme_prelude`` (the names the README takes as given: points3d, points2d, K, ...), in a
  temporary folder that holds ``matches/*.parquet``; a fresh interpreter runs them, and a
  failure names the README line. The Dask example writes ``poses/``, which is read back and
  compared with the serial solve.
* mypy checks the same blocks (prelude + blocks, one module): the README's code type-checks
  against the shipped stubs.
* Every fenced ```sh / ```bash / ```console block runs from the repository root (``sospnp`` and
  ``python`` are this interpreter), line by line under ``set -eu`` (no pipefail).
* A block right after a line ``<!-- no-test -->`` is neither run nor type-checked: use it
  sparingly, for what cannot run here (installing, the full suite, minutes-long commands) and
  say in the text where else it is exercised. Other fences (cpp, text, ...) and indented blocks
  are not code to run.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
TESTS = Path(__file__).resolve().parent
README = ROOT / "README.md"
NO_TEST = "<!-- no-test -->"
PY_LANGS = {"python", "py"}
SH_LANGS = {"sh", "bash", "shell", "console"}


@dataclass
class Block:
    lang: str
    line: int  # README line of the first code line
    code: str
    no_test: bool


def readme_blocks(text: str | None = None) -> list[Block]:
    """Every fenced block of README.md (``` or ~~~), with the no-test mark before it."""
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
        j = i + 1
        while j < len(lines) and not lines[j].strip().startswith(fence):
            j += 1
        body = [ln[len(indent):] if ln.startswith(indent) else ln for ln in lines[i + 1:j]]
        blocks.append(Block(lang, i + 2, "\n".join(body) + "\n", no_test))
        i = j + 1
    return blocks


def _python_blocks() -> list[Block]:
    return [b for b in readme_blocks() if b.lang in PY_LANGS and not b.no_test]


def _shell_blocks() -> list[Block]:
    return [b for b in readme_blocks() if b.lang in SH_LANGS and not b.no_test]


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
        """)
    got = readme_blocks(text)
    assert [(b.lang, b.line, b.code, b.no_test) for b in got] == [
        ("python", 3, "a = 1\n", False), ("sh", 8, "pip install .\n", True),
        ("python", 12, "b = 2\n", False)]


def test_readme_has_examples_and_few_exemptions():
    blocks = readme_blocks()
    py = [b for b in blocks if b.lang in PY_LANGS]
    assert len(py) >= 4 and _python_blocks(), "README.md: no ```python examples found"
    exempt = [b.line for b in blocks if b.no_test and b.lang in PY_LANGS | SH_LANGS]
    assert len(exempt) <= max(3, len(blocks) // 4), f"too many no-test blocks: lines {exempt}"


RUNNER = r"""
import sys, json, traceback
sys.path.insert(0, {tests!r})


def main():
    import readme_prelude
    readme_prelude.write_matches("matches")
    ns = {{"__name__": "__readme__"}}
    exec("from readme_prelude import *", ns)
    blocks = json.loads(open("blocks.json").read())
    for b in blocks:
        code = compile("\n" * (b["line"] - 1) + b["code"], "README.md", "exec")
        try:
            exec(code, ns)
        except BaseException:
            print("README-BLOCK-FAILED line", b["line"], file=sys.stderr)
            traceback.print_exc()
            sys.exit(1)
        print("README-BLOCK-OK", b["line"], flush=True)
    for v in list(ns.values()):  # close Dask clients (and their LocalClusters)
        if type(v).__name__ == "Client" and hasattr(v, "close"):
            cluster = getattr(v, "cluster", None)
            v.close()
            if cluster is not None:
                cluster.close()


if __name__ == "__main__":  # Dask's worker processes import this file again
    main()
"""


def test_readme_python_examples_run(tmp_path):
    pytest.importorskip("sospnp")
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    pytest.importorskip("dask.dataframe")
    pytest.importorskip("distributed")
    blocks = _python_blocks()
    (tmp_path / "blocks.json").write_text(json.dumps([b.__dict__ for b in blocks]))
    script = tmp_path / "run_readme.py"
    script.write_text(RUNNER.format(tests=str(TESTS)))
    p = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                       text=True, timeout=900)
    assert p.returncode == 0, f"a README example failed:\n{p.stderr[-6000:]}"
    assert p.stdout.count("README-BLOCK-OK") == len(blocks)

    # The Dask example wrote poses/ (Parquet): read it back, compare with the serial solve.
    import readme_prelude
    import sospnp

    if not any("to_parquet(\"poses/\")" in b.code for b in blocks):
        pytest.fail("README.md: the Dask example (poses.to_parquet(\"poses/\")) is gone")
    problems = readme_prelude.write_matches(tmp_path / "again")  # the same seeded data
    back = pd.read_parquet(tmp_path / "poses").reset_index()  # the index: problem
    back = back.sort_values("problem").reset_index(drop=True)
    assert list(back["problem"]) == list(range(len(problems)))
    for i, (X, px) in enumerate(problems):
        single = sospnp.solve_pnp(X, px, readme_prelude.K)
        R = back.loc[i, [f"R{a}{b}" for a in range(3) for b in range(3)]].to_numpy(float)
        assert np.allclose(R.reshape(3, 3), single.R, atol=1e-12, rtol=0), i
        assert back.loc[i, "cost"] == pytest.approx(single.cost, rel=1e-12, abs=1e-300)
        assert back.loc[i, "status"] == single.status and bool(back.loc[i, "certified"])


def test_readme_python_examples_typecheck(tmp_path):
    """mypy over prelude + the README's blocks, as one module (they share names)."""
    pytest.importorskip("mypy")
    pytest.importorskip("sospnp")
    blocks = _python_blocks()
    src = ["from readme_prelude import *  # noqa: F403", ""]
    for b in blocks:
        src += [f"# --- README.md line {b.line}", b.code]
    mod = tmp_path / "readme_examples.py"
    mod.write_text("\n".join(src))
    cfg = tmp_path / "mypy.ini"
    cfg.write_text(textwrap.dedent("""\
        [mypy]
        warn_unused_ignores = False
        # the blocks are separate examples: a later one may reuse a name (res) for another type
        allow_redefinition = True
        [mypy-dask.*,distributed.*,pandas.*,pyarrow.*,cv2.*,poselib.*,matplotlib.*]
        ignore_missing_imports = True
        """))
    env_path = [str(TESTS)]
    import os

    env = dict(os.environ, MYPYPATH=os.pathsep.join(env_path))
    p = subprocess.run([sys.executable, "-m", "mypy", "--config-file", str(cfg),
                        "--cache-dir", str(tmp_path / "cache"), "--no-error-summary",
                        "--show-error-codes", str(mod)],
                       capture_output=True, text=True, env=env, timeout=900, cwd=tmp_path)
    # map errors back to README lines
    lines = mod.read_text().splitlines()
    starts = [(k + 1, int(m.group(1))) for k, ln in enumerate(lines)
              if (m := re.match(r"# --- README.md line (\d+)", ln))]

    def where(n: int) -> str:
        best = [(k, r) for k, r in starts if k < n]
        if not best:
            return f"prelude line {n}"
        k, r = best[-1]
        return f"README.md:{r + n - k - 1}"

    errors = [re.sub(r"^.*?readme_examples\.py:(\d+)", lambda m: where(int(m.group(1))), ln)
              for ln in p.stdout.splitlines() if "readme_examples.py" in ln]
    assert p.returncode == 0, "mypy on the README's examples:\n" + "\n".join(
        errors or [p.stdout[-4000:], p.stderr[-2000:]])


def _shell(line: str) -> str:
    line = re.sub(r"(^|&&\s*|\|\s*|;\s*)sospnp\s", lambda m: f"{m.group(1)}{sys.executable} -m "
                  "sospnp ", line)
    return re.sub(r"(^|&&\s*|\|\s*|;\s*)python3?\s", lambda m: f"{m.group(1)}{sys.executable} ",
                  line)


@pytest.mark.parametrize("block", _shell_blocks(), ids=lambda b: f"line{b.line}")
def test_readme_shell_examples_run(block):
    pytest.importorskip("sospnp")
    cmds = [_shell(ln) for ln in block.code.splitlines()
            if ln.strip() and not ln.lstrip().startswith("#")]
    script = "set -eu\n" + "\n".join(cmds) + "\n"  # a pipe into head: its status
    p = subprocess.run(["bash", "-c", script], cwd=ROOT, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, (f"README.md line {block.line}: {block.code}\n"
                               f"{p.stdout[-3000:]}\n{p.stderr[-3000:]}")


def test_ci_runs_the_readme_install_and_test_commands():
    """.ci/run runs the README's quick start and test command (the no-test ```sh blocks of
    "Quick start") line for line, so the two cannot drift apart."""
    text = README.read_text()
    quick = text[text.index("## Quick start"):]
    quick = quick[:quick.index("\n## ", 5)]
    lines = [ln.strip() for b in readme_blocks(quick) if b.lang in SH_LANGS
             for ln in b.code.splitlines() if ln.strip() and not ln.strip().startswith("#")]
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
