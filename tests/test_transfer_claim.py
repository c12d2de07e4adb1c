"""The paper's transfer claim as a seeded statistical test, with the tools a user runs: `gac collect` (the expert's
demonstrations on the paper's training hole only, torque mode at 500 Hz), `gac train`, `gac eval` on the paper's
Case 1 (+30 deg about x, moved): GIC+GCEV inserts, CIC+CEV does not, and a one-sided Fisher exact test says the
difference is no accident (p < 0.05)."""

import json
import subprocess
import sys
from math import comb

import pytest

DEMOS = 12
TRIALS = 6


def fisher_one_sided(a: int, n1: int, b: int, n2: int) -> float:
    """P(X >= a) for X hypergeometric: a of n1 successes in group 1, b of n2 in group 2, margins fixed."""
    k, n = a + b, n1 + n2
    return sum(comb(n1, x) * comb(n2, k - x) for x in range(a, min(n1, k) + 1)) / comb(n, k)


def test_fisher_one_sided_against_hand_values():
    assert fisher_one_sided(6, 6, 0, 6) == pytest.approx(1 / 924)  # C(6,6) C(6,0) / C(12,6)
    assert fisher_one_sided(5, 6, 1, 6) == pytest.approx((comb(6, 5) * comb(6, 1) + 1) / 924)
    assert fisher_one_sided(3, 6, 3, 6) == pytest.approx(sum(comb(6, x) * comb(6, 6 - x) for x in range(3, 7)) / 924)


def _gac(*args: str) -> subprocess.CompletedProcess:
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "--log-level", "error", *args], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return r


@pytest.mark.slow
def test_gic_gcev_transfers_to_case1_and_cic_cev_does_not(tmp_path):
    from gac_runtime.apps.reproduce import TABLE1, _runtime_config

    config = str(_runtime_config(tmp_path, TABLE1))  # Table I's set-up: the paper's stops (none) and workspace
    policies = []
    for law, inp in (("gic", "gcev"), ("cic", "cev")):
        data = tmp_path / f"data_{law}"
        _gac("collect", "--law", law, "--task", "paper_train", "--episodes", str(DEMOS), "--workers", "2", "--out",
             str(data), "--config", config)
        ck = tmp_path / f"{law}_{inp}.pt"
        _gac("train", "--data", str(data), "--input", inp, "--out", str(ck), "--epochs", "80")
        policies += ["--policy", str(ck)]
    _gac("eval", *policies, "--tasks", "paper_case1", "--trials", str(TRIALS), "--workers", "2", "--config", config,
         "--plot", str(tmp_path / "eval.png"), "--summary-json", str(tmp_path / "eval.json"))
    r = json.loads((tmp_path / "eval.json").read_text())["results"]
    gic, cic = r["GIC+GCEV"]["paper_case1"]["successes"], r["CIC+CEV"]["paper_case1"]["successes"]
    assert gic >= TRIALS - 1 and cic <= 1, r
    assert fisher_one_sided(gic, TRIALS, cic, TRIALS) < 0.05
