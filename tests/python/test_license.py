"""The licence: a BSD-3-Clause LICENSE at the root, matching the metadata, in the sdist (built
by scikit-build-core, no compiler needed) and in the installed distribution's metadata."""

from __future__ import annotations

import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_license_file_is_bsd3_and_matches_metadata():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("BSD 3-Clause License")
    assert "the sospnp authors" in text
    assert "Neither the name of the copyright holder" in text  # clause 3
    assert 'license = { text = "BSD-3-Clause" }' in (ROOT / "pyproject.toml").read_text()


def test_sdist_contains_license(tmp_path):
    pytest.importorskip("scikit_build_core")
    code = (
        "import sys; from scikit_build_core.build import build_sdist; "
        "print(build_sdist(sys.argv[1]))"
    )
    p = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    name = p.stdout.strip().splitlines()[-1]
    with tarfile.open(tmp_path / name) as t:
        names = t.getnames()
    top = name[: -len(".tar.gz")]
    assert f"{top}/LICENSE" in names
    assert f"{top}/python/sospnp/data/SQPNP_LICENSE" in names  # the shipped data's licence


def test_installed_distribution_carries_license():
    from importlib import metadata

    try:
        dist = metadata.distribution("sospnp")
    except metadata.PackageNotFoundError:
        pytest.skip("sospnp is not installed as a distribution (a development checkout)")
    sospnp = pytest.importorskip("sospnp")
    installed = Path(str(dist.locate_file("sospnp/__init__.py"))).resolve()
    if installed != Path(sospnp.__file__).resolve():
        pytest.skip("the sospnp imported is not the installed distribution (PYTHONPATH)")
    files = [str(f) for f in (dist.files or [])]
    assert any(f.endswith("LICENSE") and ".dist-info" in f for f in files), files[:20]


def test_installed_metadata_has_classifiers_and_keywords():
    """Issue 26's trap: the metadata had no classifiers. The installed distribution's say the
    licence, typing (py.typed ships) and every Python 3 minor version from requires-python on up
    to the newest listed; no project URLs are given (none verifiable: pyproject.toml)."""
    from importlib import metadata

    try:
        meta = metadata.metadata("sospnp")
    except metadata.PackageNotFoundError:
        pytest.skip("sospnp is not installed as a distribution (a development checkout)")
    cls = meta.get_all("Classifier") or []
    assert "License :: OSI Approved :: BSD License" in cls
    assert "Typing :: Typed" in cls
    assert meta["Keywords"] and "pnp" in meta["Keywords"]
    minor = int(meta["Requires-Python"].split(">=3.")[1].split(",")[0])
    listed = sorted(
        int(c.rsplit(".", 1)[1])
        for c in cls
        if c.startswith("Programming Language :: Python :: 3.")
    )
    assert listed and listed[0] == minor and listed == list(range(minor, listed[-1] + 1)), listed
