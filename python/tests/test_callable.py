"""A Python callable as the metric: exact at new vertices, deterministic, interruptible."""

import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import cadapt
from conftest import repo


@pytest.fixture(scope="module")
def cube():
    return cadapt.Model.load(repo("models/cube/cube.step")), cadapt.Mesh.load(
        repo("models/cube/cube.msh"))


def test_a_callable_is_the_preset_it_computes(cube):
    model, mesh = cube
    calls = []

    def iso(points):
        calls.append(len(points))
        return np.full(len(points), 0.2)

    out_f, rep_f = cadapt.adapt(model, mesh, iso)
    out_p, rep_p = cadapt.adapt(model, mesh, "iso:0.2")
    np.testing.assert_array_equal(out_f.points, out_p.points)
    np.testing.assert_array_equal(out_f.tets, out_p.tets)
    assert rep_f.to_dict()["metric"] == "python:iso"
    # Once over the mesh, then point by point at new vertices.
    assert calls[0] == mesh.n_vertices and set(calls[1:]) == {1}


def test_an_anisotropic_callable_gives_the_same_mesh_on_any_thread_count(cube):
    model, mesh = cube

    def layer(points):
        # Size 0.04 across z = 0.5 growing to 0.3, 0.3 along it: tensors in MMG order.
        hz = 0.3 - 0.26 * np.exp(-np.abs(points[:, 2] - 0.5) / 0.1)
        m = np.zeros((len(points), 6))
        m[:, 0] = m[:, 2] = 1 / 0.3**2
        m[:, 5] = 1 / hz**2
        return m

    a, ra = cadapt.adapt(model, mesh, layer, threads=1)
    b, rb = cadapt.adapt(model, mesh, layer, threads=2)
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.tets, b.tets)
    assert ra.converged and ra.snap_failures == 0
    s = cadapt.stats(a, layer)
    assert s["length"]["in_07_15"] > 0.6
    # The layer is resolved: vertices crowd into it (2.9 times as many as in a band as
    # thick far from it, when measured).
    z = a.points[:, 2]
    assert np.sum(np.abs(z - 0.5) < 0.1) > 2 * np.sum(np.abs(z - 0.15) < 0.1)


def test_ctrl_c_raises_keyboard_interrupt_and_returns_nothing(tmp_path):
    out = tmp_path / "never.msh"
    script = textwrap.dedent(f"""
        import sys, cadapt
        model = cadapt.Model.load({str(repo("models/cube/cube.step"))!r})
        mesh = cadapt.Mesh.load({str(repo("models/cube/cube.msh"))!r})
        print("started", flush=True)
        try:
            result = cadapt.adapt(model, mesh, "shock:0.6", max_iterations=10000)
            result[0].save({str(out)!r})
            print("finished", flush=True)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
    """)
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "started"
    # Let it get into the adaptation (reading and classifying take well under a second).
    try:
        p.wait(timeout=3)
    except subprocess.TimeoutExpired:
        pass
    p.send_signal(signal.SIGINT)
    rest, _ = p.communicate(timeout=300)
    if "finished" in rest:
        pytest.skip("the adaptation finished before the signal (a very fast machine)")
    assert rest.strip() == "interrupted" and p.returncode == 0
    assert not out.exists()
