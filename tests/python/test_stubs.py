"""The type stubs (__init__.pyi) and the docstrings describe the module that was built."""
import ast
import pathlib

import geosem

STUB = pathlib.Path(geosem.__file__).with_name("__init__.pyi")


def test_stubs_name_every_public_name_and_member():
    tree = ast.parse(STUB.read_text())
    top = {n.name: n for n in tree.body if isinstance(n, (ast.ClassDef, ast.FunctionDef))}
    assert set(geosem.__all__) - {"HAVE_NETWORK", "__version__"} == set(top)
    for name, node in top.items():
        if not isinstance(node, ast.ClassDef) or name == "Error":
            continue
        cls = getattr(geosem, name)
        members = {k for k in dir(cls) if not k.startswith("_")}
        stubbed = {f.name for f in node.body if isinstance(f, ast.FunctionDef) and not f.name.startswith("_")}
        assert members == stubbed, name


def test_every_public_callable_has_a_docstring():
    for name in geosem.__all__:
        obj = getattr(geosem, name)
        if callable(obj):
            assert obj.__doc__ and len(obj.__doc__) > 40, name
    for cls in (geosem.Mapper, geosem.Pipeline, geosem.Sequence):
        for k in dir(cls):
            if not k.startswith("_") and callable(getattr(cls, k)):
                assert getattr(cls, k).__doc__, f"{cls.__name__}.{k}"
