"""python/examples/bracket.py runs and writes what it says."""

import subprocess
import sys

from conftest import repo


def test_bracket_example_writes_mesh_vtu_and_plots(tmp_path):
    r = subprocess.run([sys.executable, str(repo("python/examples/bracket.py")), str(tmp_path)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "check: passed" in r.stdout
    for f in ["bracket.msh", "bracket.vtu", "edge-lengths.svg", "quality.svg"]:
        assert (tmp_path / f).stat().st_size > 0, f
    assert "('hole', " not in r.stdout and "(2, 1, 'hole')" in r.stdout
