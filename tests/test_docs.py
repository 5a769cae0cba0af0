"""Every public function documents each of its parameters in a numpydoc Parameters section."""

import inspect
import re

import pytest

import workbench as wb
from workbench import certificates, cli, files, stability

PUBLIC = sorted({(mod.__name__, name) for mod in (wb, certificates, stability, files, cli)
                 for name in getattr(mod, "__all__", [])
                 if inspect.isfunction(getattr(mod, name))})


@pytest.mark.parametrize("module, name", PUBLIC, ids=[f"{m}.{n}" for m, n in PUBLIC])
def test_parameters_are_documented(module, name):
    import importlib

    func = getattr(importlib.import_module(module), name)
    doc = inspect.getdoc(func) or ""
    assert doc, f"{module}.{name} has no docstring"
    params = [p.name for p in inspect.signature(func).parameters.values()
              if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
    if not params:
        return
    assert "Parameters\n----------" in doc, f"{module}.{name} has no Parameters section"
    section = doc.split("Parameters\n----------", 1)[1]
    missing = [p for p in params
               if not re.search(rf"(^|[\s,`]){re.escape(p)}([\s,:`]|$)", section)]
    assert not missing, f"{module}.{name} does not document {missing}"


def test_the_public_surface_is_covered():
    assert len(PUBLIC) >= 40


@pytest.mark.parametrize("module, name", PUBLIC, ids=[f"{m}.{n}" for m, n in PUBLIC])
def test_returns_are_documented(module, name):
    import importlib

    func = getattr(importlib.import_module(module), name)
    ret = inspect.signature(func).return_annotation
    if ret is None or ret == "None":
        return
    doc = inspect.getdoc(func) or ""
    assert "Returns\n-------" in doc, f"{module}.{name} has no Returns section"


def test_every_public_function_has_a_return_annotation():
    import inspect

    import workbench as wb

    missing = [name for name in wb.__all__ if inspect.isfunction(getattr(wb, name))
               and inspect.signature(getattr(wb, name)).return_annotation
               is inspect.Signature.empty]
    assert missing == []
