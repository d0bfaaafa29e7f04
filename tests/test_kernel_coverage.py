"""The tessellation and free-cell kernels are covered by tests that run them *as Python* (numba's JIT off).

Coverage cannot see inside compiled code, so a kernel's line counts only when the interpreter runs it. This gate
runs the tests marked ``jit_free`` (those of ``test_tessellation.py`` and ``test_freecell.py`` that need no DEM
packing) once more in a subprocess with ``NUMBA_DISABLE_JIT=1`` under ``coverage``, and asserts two things:

* they pass as Python too: the kernels mean the same thing interpreted as compiled (numba's semantics differ from
  Python's in places: integer overflow, division by zero, typed containers), so a test that holds only compiled
  is a finding;
* each of ``tessellation.py``, ``freecell/__init__.py`` and ``freecell/_kernels.py`` is covered to at least :data:`MIN_PERCENT` of its statements
  (kernels and Python together): a branch of a kernel no test reaches shows up here.

Interpreted, the free cell model's blocks are 256 attempts instead of 65,536 (``conftest.py`` sets it when the JIT
is off): the same draws in smaller blocks, the same properties tested, minutes fewer.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numba
import pytest

ROOT = Path(__file__).resolve().parents[1]

#: The modules whose kernels the gate covers.
COVERED = ("src/quadrons/tessellation.py", "src/quadrons/freecell/__init__.py", "src/quadrons/freecell/_kernels.py")
#: Least share of each covered module's statements the JIT-free tests must run (percent). Fixed with the gate
#: (issue 20): a kernel branch that no test reaches, or a test deselected, lowers it.
MIN_PERCENT = 90.0
#: The test files whose ``jit_free`` tests the gate runs.
TEST_FILES = ("tests/test_tessellation.py", "tests/test_freecell.py")


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="this is the gate's own interpreted run")
def test_kernels_run_as_python_and_are_covered(tmp_path):
    data = tmp_path / ".coverage"
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", COVERAGE_FILE=str(data))
    include = ",".join(f"*/{p.split('/', 1)[1]}" for p in COVERED)
    run = [sys.executable, "-m", "coverage", "run", f"--include={include}", "-m", "pytest", "-q", "-p",
           "no:cacheprovider", "-m", "jit_free", *TEST_FILES]
    result = subprocess.run(run, cwd=ROOT, env=env, capture_output=True, text=True, timeout=3000)
    assert result.returncode == 0, f"the jit_free tests fail as Python:\n{result.stdout[-4000:]}{result.stderr[-2000:]}"
    assert " passed" in result.stdout and " deselected" in result.stdout  # the marker selected a subset
    report = tmp_path / "coverage.json"
    subprocess.run([sys.executable, "-m", "coverage", "json", "-o", str(report), "-q"], cwd=ROOT, env=env,
                   check=True, capture_output=True, timeout=600)
    files = json.loads(report.read_text())["files"]
    percent = {}
    for name in COVERED:
        hits = [k for k in files if k.replace(os.sep, "/").endswith(name)]
        assert len(hits) == 1, f"coverage saw no {name} (the tests did not import it): {sorted(files)}"
        percent[name] = files[hits[0]]["summary"]["percent_covered"]
    low = {k: round(v, 1) for k, v in percent.items() if v < MIN_PERCENT}
    assert not low, f"statements covered without the JIT below {MIN_PERCENT} %: {low}"
