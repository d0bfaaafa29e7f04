"""The examples in the docstrings run and print what they show (``python -m doctest``, through pytest).

Only examples whose output does not depend on the CPU are written (integer counts, exact binary fractions, values
rounded well beyond their floating-point error), so they hold on any machine.
"""

from __future__ import annotations

import doctest
import importlib

import pytest

#: Modules whose docstrings carry examples: the public entry points (tessellate, Packing.replicate, a PDF
#: helper, the free cell model) and the small ground-floor utilities.
MODULES = ["quadrons.tessellation", "quadrons.packing", "quadrons.statistics.pdfs", "quadrons.freecell",
           "quadrons.box", "quadrons.assemblies", "quadrons.checks", "quadrons.cache", "quadrons.presets",
           "quadrons.tables"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    tests = [t for t in finder.find(module, name) if t.examples]
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for t in tests:
        runner.run(t)
    result = runner.summarize(verbose=False)
    assert result.failed == 0
    assert result.attempted > 0, f"{name} has no examples"
