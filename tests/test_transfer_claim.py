"""The paper's transfer claim as a seeded statistical test: policies behaviour-cloned from expert demonstrations on the
default hole only, in torque mode at 500 Hz; on the paper's Case 1 (+30 deg about x, moved) GIC+GCEV inserts and
CIC+CEV does not, and a one-sided Fisher exact test says the difference is no accident (p < 0.05)."""

from math import comb

import pytest

from gac_runtime.apps.expert import ExpertSchedule, ScriptedExpert
from gac_runtime.common import log
from gac_runtime.control.task import load_task
from gac_runtime.core.mapping import PAPER_MAPPING
from gac_runtime.learning.train import TrainConfig, train
from gac_runtime.runtime import Runtime, load_run_config, make_robot
from gac_runtime.runtime.config import torque_overrides

DEMOS = 10
TRIALS = 6


def _cfg(law: str, seed: int, **more):
    return load_run_config(overrides={"gain_channel.enabled": False, "loop.pacing": "robot", "controller.law": law,
                                      "link.sim.seed": seed, "episode.seed": seed, **torque_overrides(), **more})


def fisher_one_sided(a: int, n1: int, b: int, n2: int) -> float:
    """P(X >= a) for X hypergeometric: a of n1 successes in group 1, b of n2 in group 2, margins fixed."""
    k, n = a + b, n1 + n2
    return sum(comb(n1, x) * comb(n2, k - x) for x in range(a, min(n1, k) + 1)) / comb(n, k)


def test_fisher_one_sided_against_hand_values():
    assert fisher_one_sided(6, 6, 0, 6) == pytest.approx(1 / 924 * 1)  # C(6,6)C(6,0)/C(12,6)
    assert fisher_one_sided(3, 6, 3, 6) == pytest.approx(sum(comb(6, x) * comb(6, 6 - x) for x in range(3, 7)) / 924)


@pytest.fixture(scope="module")
def policies(tmp_path_factory):
    log.configure("error")
    train_task = load_task("paper_train")
    out = {}
    for law, inp in (("gic", "gcev"), ("cic", "cev")):
        d = tmp_path_factory.mktemp(f"demos_{law}")
        for seed in range(DEMOS):
            cfg = _cfg(law, seed, **{"record.dir": str(d), "record.auto": True})
            Runtime(cfg, make_robot(cfg, train_task), train_task,
                    source=ExpertSchedule(ScriptedExpert(seed=seed), PAPER_MAPPING)).run()
        ck = d / f"{law}_{inp}.pt"
        train([d], ck, TrainConfig(input=inp, max_epochs=80, patience=15), progress=False)
        out[law] = (ck, inp)
    return out


@pytest.mark.slow
def test_gic_gcev_transfers_to_case1_and_cic_cev_does_not(policies):
    task = load_task("paper_case1")
    wins = {}
    for law, (ck, inp) in policies.items():
        wins[law] = 0
        for i in range(TRIALS):
            cfg = _cfg(law, 1000 + i, **{"policy.checkpoint": str(ck), "policy.input": inp,
                                         "link.sim.emulator.seed_stream": "test"})
            wins[law] += Runtime(cfg, make_robot(cfg, task), task).run().success
    assert wins["gic"] >= TRIALS - 1 and wins["cic"] <= 1, wins
    assert fisher_one_sided(wins["gic"], TRIALS, wins["cic"], TRIALS) < 0.05
