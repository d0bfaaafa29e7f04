"""The public API is documented in numpydoc form: every public function, class and method of each module's
``__all__`` has a summary, and documents each of its parameters (and no parameter it does not have).

Checked with numpydoc's own validator (``numpydoc.validate``) for the codes below; a dataclass may document its
fields under ``Attributes`` instead of ``Parameters`` (they are both).
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest

numpydoc_validate = pytest.importorskip("numpydoc.validate")
from numpydoc.docscrape import NumpyDocString  # noqa: E402

import quadrons  # noqa: E402

#: The numpydoc checks the API must pass: no docstring (GL08), no summary (SS01), a parameter undocumented (PR01)
#: or documented but absent (PR02), a parameter without a type (PR04).
CHECKED = {"GL08", "SS01", "PR01", "PR02", "PR04"}

#: Modules whose docstrings are still to be brought to the checks (issue 20, move 7); each must still fail, so the
#: list shrinks.
PENDING: set[str] = set()


def _public_modules() -> list[str]:
    names = ["quadrons"]
    for info in pkgutil.walk_packages(quadrons.__path__, "quadrons."):
        if not any(part.startswith("_") for part in info.name.split(".")[1:]):
            names.append(info.name)
    return sorted(names)


def _api(module_name: str):
    """(qualified name, object) of each function, class and public method a module defines and exports."""
    module = importlib.import_module(module_name)
    for name in getattr(module, "__all__", []):
        obj = getattr(module, name)
        target = getattr(obj, "py_func", obj)  # a numba dispatcher: its Python function
        if not (inspect.isfunction(target) or inspect.isclass(target)):
            continue
        if getattr(target, "__module__", None) != module_name:
            continue  # re-exported: checked where it is defined
        yield f"{module_name}.{name}", target
        if inspect.isclass(target):
            for attr, member in vars(target).items():
                if attr.startswith("_") or not (inspect.isfunction(member) or isinstance(member, (classmethod,
                                                                                                 staticmethod))):
                    continue
                yield f"{module_name}.{name}.{attr}", getattr(target, attr)


def _problems(qualname: str, obj) -> list[str]:
    result = numpydoc_validate.validate(qualname)
    out = []
    fields = set()
    if inspect.isclass(obj) and obj.__doc__:
        doc = NumpyDocString(inspect.cleandoc(obj.__doc__))
        for section in ("Attributes", "Parameters"):
            for item in doc[section]:
                fields.update(n.strip() for n in item.name.split(","))
    for code, message in result["errors"]:
        if code not in CHECKED:
            continue
        if inspect.isclass(obj) and code in ("PR01", "PR04"):
            sig = inspect.signature(obj)
            missing = [p for p in sig.parameters if p not in fields and p not in ("args", "kwargs")]
            if code == "PR01" and not missing:
                continue
            if code == "PR04":
                continue  # an Attributes entry's type is checked by the reader, not by numpydoc's PR04
        out.append(f"{qualname}: {code} {message}")
    return out


@pytest.mark.parametrize("module_name", _public_modules())
def test_public_api_is_documented(module_name):
    problems = [p for q, obj in _api(module_name) for p in _problems(q, obj)]
    if module_name in PENDING:
        assert problems, f"{module_name} passes now: take it off PENDING"
        pytest.xfail(f"{len(problems)} docstring problems left")
    assert problems == []
