"""docs/localization.md: its ```python blocks run, in order, in one namespace (the loop over the
synthetic queries asserts the inlier counts and position errors itself)."""

import re
from pathlib import Path

import pytest

pytest.importorskip("sospnp")
pytest.importorskip("pycolmap")
pytest.importorskip("poselib")

DOC = Path(__file__).resolve().parents[2] / "docs" / "localization.md"


def test_localization_page_runs(capsys):
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    assert len(blocks) == 2
    ns: dict = {}
    for code in blocks:
        exec(compile(code, str(DOC), "exec"), ns)
    out = capsys.readouterr().out
    assert out.count("inliers") == 6 and "not localized" not in out
