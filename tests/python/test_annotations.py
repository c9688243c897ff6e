"""Every public function of the installed package is annotated: each parameter and the return.

Public: the names of each public module (no part of its dotted name starts with '_') in its
``__all__``, or not starting with '_' where it has none, that are functions or classes defined
in sospnp; of a class, its methods and properties not starting with '_', and ``__init__`` and
``__call__``. Functions of the native module (sospnp._core) have generated stubs and are not
walked here (mypy checks their callers: test_docs.py::test_mypy_on_the_installed_package)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from collections.abc import Callable, Iterator
from types import ModuleType
from typing import Any

import pytest

sospnp = pytest.importorskip("sospnp")


def _public_modules() -> Iterator[ModuleType]:
    yield sospnp
    for info in pkgutil.walk_packages(sospnp.__path__, "sospnp."):
        parts = info.name.split(".")[1:]
        if any(p.startswith("_") for p in parts):
            continue
        try:
            yield importlib.import_module(info.name)
        except ModuleNotFoundError as exc:  # an optional extra that is not installed
            if exc.name and exc.name.split(".")[0] == "sospnp":
                raise


def _public_names(module: ModuleType) -> list[str]:
    names = getattr(module, "__all__", None)
    if names is None:
        names = [n for n in vars(module) if not n.startswith("_")]
    return list(names)


def _ours(obj: Any) -> bool:
    mod = getattr(obj, "__module__", None) or ""
    return (mod == "sospnp" or mod.startswith("sospnp.")) and mod != "sospnp._core"


def missing_annotations(fn: Callable[..., Any], qualname: str) -> list[str]:
    """The parameters (``qualname(name)``) and the return (``qualname -> ?``) of fn that have
    no annotation; the first parameter of a method (self, cls) needs none."""
    sig = inspect.signature(fn)
    out = []
    for k, (name, p) in enumerate(sig.parameters.items()):
        if k == 0 and name in ("self", "cls"):
            continue
        if p.annotation is inspect.Parameter.empty:
            out.append(f"{qualname}({name})")
    if sig.return_annotation is inspect.Signature.empty:
        out.append(f"{qualname} -> ?")
    return out


def _class_functions(cls: type) -> Iterator[tuple[str, Callable[..., Any]]]:
    for name, attr in vars(cls).items():
        if name.startswith("_") and name not in ("__init__", "__call__"):
            continue
        if isinstance(attr, (staticmethod, classmethod)):
            attr = attr.__func__
        elif isinstance(attr, property):
            attr = attr.fget
        if inspect.isfunction(attr):
            yield f"{cls.__module__}.{cls.__qualname__}.{name}", attr


def public_functions() -> dict[str, Callable[..., Any]]:
    """qualified name -> function, for every public function and method of the package."""
    out: dict[str, Callable[..., Any]] = {}
    for module in _public_modules():
        for name in _public_names(module):
            obj = getattr(module, name, None)
            if not _ours(obj):
                continue
            if inspect.isfunction(obj):
                out[f"{obj.__module__}.{obj.__qualname__}"] = obj
            elif inspect.isclass(obj):
                out.update(_class_functions(obj))
    return out


def test_the_check_finds_a_missing_annotation() -> None:
    def half(a: int, b, *, c: int = 0):  # noqa: ANN001, ANN202 (the point of the test)
        return a

    assert missing_annotations(half, "half") == ["half(b)", "half -> ?"]


def test_every_public_function_is_annotated() -> None:
    functions = public_functions()
    # the walk reaches the package: the entry points and the methods of its classes
    for name in (
        "sospnp.solve_pnp",
        "sospnp.solve_pnpl",
        "sospnp.batch.solve_pnp_batch",
        "sospnp.robust.estimate_pose_ransac",
        "sospnp.rig.Rig.solve",
        "sospnp.camera.Camera.__init__",
        "sospnp.camera.Camera.fx",
        "sospnp.options.SolveOptions.__init__",
    ):
        assert name in functions, f"{name} not reached by the walk"
    missing = [m for name, fn in sorted(functions.items()) for m in missing_annotations(fn, name)]
    assert not missing, f"{len(missing)} missing annotations:\n" + "\n".join(missing)
