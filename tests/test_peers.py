"""The peers' published steps (benchmarks/peers.py) give this runtime's answers on the same inputs.

An independent check of the laws as well as of the benchmark: EquiContact's admittance step and the paper code's GIC
step are written from their own sources' math (column vectors, full gain matrices, inv(M), scipy's expm), ours from
the paper's equations on diagonals and compiled kernels.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("scipy")

_spec = importlib.util.spec_from_file_location("peers", Path(__file__).resolve().parents[1] / "benchmarks" / "peers.py")
peers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(peers)


@pytest.fixture(scope="module")
def xs():
    return peers.inputs(300, np.random.default_rng(7))


def test_equicontact_step_equals_ours(xs):
    r = peers.admittance(xs)
    d = r["max_rel_difference"]
    assert d["V"] < 1e-12 and d["f_G"] < 1e-12 and d["pose_command"] < 1e-12, d


def test_paper_gic_step_equals_ours(xs):
    r = peers.impedance(xs)
    d = r["max_rel_difference"]
    assert d["tau"] < 1e-12 and d["f_G"] < 1e-12, d


def test_a_wrong_law_would_show(xs):
    """The comparison can fail: with R_d^T (p - p_d) in place of R^T R_d ... (p - p_d) the peer disagrees."""
    x = xs[150]
    g, g_d, k = x["g"], x["g_d"], x["k"]
    R, p, R_d, p_d = g[:3, :3], g[:3, 3], g_d[:3, :3], g_d[:3, 3]
    wrong = R_d @ (k[:3] * (R_d.T @ (p - p_d)))  # f_p in the goal frame's axes, not the body's
    _, fg, _, _ = peers.equicontact_step(p, R, x["V"], x["T_e"], p_d, R_d, np.diag(k[:3]), np.diag(k[3:]),
                                         np.diag(x["d"]), np.diag(peers.M), peers.DT)
    assert np.abs(wrong - fg[:3]).max() > 1e-6
