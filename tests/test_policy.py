"""Behaviour cloning: training, checkpoints, the numpy forward pass, the policy in the loop, gac eval."""

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gac_runtime.core.mapping import PAPER_MAPPING
import torch

from gac_runtime.common.config import load
from gac_runtime.data.dataset import Dataset
from gac_runtime.apps.expert import ExpertSchedule, ScriptedExpert
from gac_runtime.core.mapping import ActionMapping
from gac_runtime.apps.procs import free_udp_port
from gac_runtime.learning.policy import NumpyPolicy, PolicyError, build_mlp, load_checkpoint, save_checkpoint
from gac_runtime.robots.sim.config import SimRobotConfig
from gac_runtime.runtime import LinkConfig, PolicyConfig, RecordConfig, RunConfig, Runtime, make_robot
from gac_runtime.control.task import load_task
from gac_runtime.learning.train import TrainConfig, train

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
from conftest import ENV


def base_cfg():
    cfg = load(CONFIGS / "runtime.yaml", RunConfig)
    return replace(cfg, loop=replace(cfg.loop, pacing="robot"), gain_channel=replace(cfg.gain_channel, enabled=False))


@pytest.fixture(scope="module")
def demo_data(tmp_path_factory):
    """12 expert episodes on default, recorded in-process (the expert as the base gain source)."""
    out = tmp_path_factory.mktemp("demos")
    cfg = replace(base_cfg(), record=RecordConfig(dir=str(out), auto=True))
    task = load_task("default")
    for seed in range(12):
        c = replace(cfg, link=LinkConfig(kind="sim", sim=SimRobotConfig(seed=seed)))
        rt = Runtime(c, make_robot(c, task), task, source=ExpertSchedule(ScriptedExpert(seed=seed), PAPER_MAPPING))
        assert rt.run().success
    from gac_runtime.data.dataset import Dataset

    assert {ep.meta["gain_source"] for ep in Dataset(out).episodes()} == {"ExpertSchedule"}
    return out


@pytest.fixture(scope="module")
def trained(demo_data, tmp_path_factory):
    out = tmp_path_factory.mktemp("policy") / "gac_gcev.pt"
    s = train([demo_data], out, TrainConfig(input="gcev", max_epochs=150, patience=20), plot=out.with_suffix(".png"), progress=False)
    return out, s


def test_numpy_forward_equals_torch():
    model = build_mlp((16, 16))
    path = Path(os.environ.get("TMPDIR", "/tmp")) / f"np_fwd_{os.getpid()}.pt"
    save_checkpoint(path, model, "gcev", "gac", (16, 16), ActionMapping(), {})
    pol = NumpyPolicy(load_checkpoint(path))
    x = np.random.default_rng(0).normal(size=(50, 6))
    with torch.no_grad():
        ref = model(torch.from_numpy(x.astype(np.float32))).numpy()
    assert np.allclose(np.array([pol(v) for v in x]), ref, atol=1e-5)
    path.unlink()


@pytest.mark.long(15)
def test_training_lowers_validation_loss_and_writes_a_loadable_checkpoint(trained, demo_data):
    path, s = trained
    assert s["best_val_loss"] < 0.5 * s["initial_val_loss"], s
    assert s["episodes"] == 12 and s["law"] == "gac"
    ck = load_checkpoint(path)
    assert ck.input == "gcev" and ck.method == "GAC+GCEV" and ck.hidden == (128, 128, 128)
    assert ck.meta["dataset_hash"] == s["dataset_hash"] and ck.meta["versions"]["torch"] == torch.__version__
    assert ck.meta["train_episodes"] + ck.meta["val_episodes"] == 12  # split by episode
    assert path.with_suffix(".png").stat().st_size > 1000
    # the policy reproduces the recorded actions it was trained on, roughly
    a = Dataset(demo_data).arrays(("e_G", "action"))
    pol = NumpyPolicy(ck)
    pred = np.array([pol(x) for x in a["e_G"][::10]])
    assert np.mean((pred - np.clip(a["action"][::10], -1, 1)) ** 2) < s["initial_val_loss"]


@pytest.mark.slow
def test_mismatched_checkpoints_are_refused(trained):
    path, _ = trained
    cfg = replace(base_cfg(), link=LinkConfig(kind="sim"), policy=PolicyConfig(checkpoint=str(path), input="cev"))
    task = load_task("default")
    with pytest.raises(PolicyError, match="policy input is 'gcev' but the runtime is configured for 'cev'"):
        Runtime(cfg, make_robot(cfg, task), task)
    other = replace(cfg.controller, mapping=replace(cfg.controller.mapping, damping_factor=6.0))
    cfg2 = replace(cfg, controller=other, policy=PolicyConfig(checkpoint=str(path), input="gcev"))
    with pytest.raises(PolicyError, match="action mapping"):
        Runtime(cfg2, make_robot(cfg2, task), task)
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "run", "--link", "sim", "--gains", f"policy:{path}",
                        "--policy-input", "cev"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "policy input is 'gcev'" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "run", "--link", "sim", "--gains", "policy:/nonexistent.pt"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "no such checkpoint" in r.stderr


@pytest.mark.slow
def test_policy_scheduled_run_in_lockstep_completes_default(trained, tmp_path, emulator):
    path, _ = trained
    port = free_udp_port()
    emu = emulator("--mode", "lockstep", "--port", str(port), "--sessions", "1", "--seed", "77")
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "--log-level", "warning", "run", "--port", str(port), "--gain-port", "0",
                        "--gains", f"policy:{path}", "--quiet", "--stale-ticks", "625", "--summary-json", str(tmp_path / "r.json")],
                       capture_output=True, text=True, timeout=120, env=ENV)
    emu.wait(timeout=20)
    s = json.loads((tmp_path / "r.json").read_text())
    assert r.returncode == 0, r.stdout + r.stderr
    assert s["success"] and s["phase"] == "policy"
    banner = r.stdout.splitlines()[0]  # the run names the checkpoint that schedules its gains
    assert f"gains from policy {path}, gain channel udp://127.0.0.1:" in banner, banner


@pytest.mark.slow
def test_gac_eval_writes_a_well_formed_summary(trained, tmp_path):
    path, _ = trained
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "--log-level", "error", "eval", "--policy", str(path),
                        "--tasks", "default,case1", "--trials", "2", "--workers", "2", "--plot", str(tmp_path / "e.png"),
                        "--summary-json", str(tmp_path / "e.json")], capture_output=True, text=True, timeout=300, env=ENV)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "e.json").read_text())
    assert set(s["results"]) == {"GAC+GCEV"}
    for task in ("default", "case1"):
        cell = s["results"]["GAC+GCEV"][task]
        assert cell["trials"] == 2 and 0 <= cell["successes"] <= 2
    assert len(s["details"]) == 4 and {d["seed"] for d in s["details"]} == {1000, 1001}
    assert "| GAC+GCEV |" in r.stdout and (tmp_path / "e.png").stat().st_size > 1000


def test_a_udp_gain_command_overrides_the_policy(trained):
    """A person's hand beats the policy: same arbiter, same clamps and slew."""
    import time as _time

    from gac_runtime.control.arbiter import GainArbiter, GainChannelConfig
    from gac_runtime.runtime.gain_server import GainServer
    from gac_runtime.transport.gain_client import GainClient
    from gac_runtime.core.mapping import PAPER_MAPPING
    from gac_runtime.learning.policy import PolicySchedule

    path, _ = trained
    policy = PolicySchedule(load_checkpoint(path), PAPER_MAPPING)
    cfg = GainChannelConfig(port=0, slew_tau_s=0.0)
    arb = GainArbiter(cfg, PAPER_MAPPING, 0.008)
    srv = GainServer(cfg, arb)
    try:
        e_G = np.array([0.01, -0.01, -0.12, 0.02, 0.0, 0.01])
        k_policy = policy.stiffness(e_G, 0.0)
        k, _ = arb.step(k_policy, _time.monotonic())
        assert arb.source == "base" and np.allclose(k, np.clip(k_policy, arb.k_min, arb.k_max))
        with GainClient("127.0.0.1", srv.address[1]) as c:
            c.set([111, 222, 333], [44, 55, 66])
            _time.sleep(0.05)
            srv.poll(_time.monotonic())
            k, _ = arb.step(policy.stiffness(e_G, 0.0), _time.monotonic())
            assert arb.source == "udp" and np.allclose(k, [111, 222, 333, 44, 55, 66])
            c.defaults()
            _time.sleep(0.05)
            srv.poll(_time.monotonic())
            k, _ = arb.step(policy.stiffness(e_G, 0.0), _time.monotonic())
            assert arb.source == "base" and np.allclose(k, np.clip(k_policy, arb.k_min, arb.k_max))
    finally:
        srv.close()


@pytest.mark.long(13)
def test_eval_trial_plots_and_tilt_sweep(trained, tmp_path):
    from gac_runtime.control.task import load_task

    path, _ = trained
    mine = tmp_path / "tasks" / "mine.yaml"  # a task given by its file: its recordings go in a folder of its name
    mine.parent.mkdir()
    mine.write_text(Path(load_task("default").source).read_text().replace("name: default", "name: mine"))
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "--log-level", "error", "eval", "--policy", str(path),
                        "--tasks", str(mine), "--trials", "1", "--workers", "1", "--plot", str(tmp_path / "e.png"),
                        "--plot-trials", str(tmp_path / "trials"), "--summary-json", str(tmp_path / "e.json")],
                       capture_output=True, text=True, timeout=300, env=ENV)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "e.json").read_text())
    assert len(s["trial_plots"]) == 1 and Path(s["trial_plots"][0]).stat().st_size > 1000
    assert Path(s["trial_plots"][0]).name == "GAC_GCEV_mine_1000.png"
    assert len(list((tmp_path / "trials" / "recordings" / "GAC_GCEV" / "mine").glob("*.gacrec"))) == 1
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "--log-level", "error", "eval", "--policy", str(path),
                        "--sweep", "x:0:30:30", "--trials", "1", "--workers", "2", "--plot", str(tmp_path / "s.png"),
                        "--summary-json", str(tmp_path / "s.json")], capture_output=True, text=True, timeout=300, env=ENV)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["angles_deg"] == [0.0, 30.0] and s["method"] == "GAC+GCEV" and (tmp_path / "s.png").stat().st_size > 1000
    assert len(s["results"]) == 2 and all(v["trials"] == 1 for v in s["results"].values())  # JSON keys: the angles
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "eval", "--policy", str(path), "--sweep", "w:0:1"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--sweep: expected AXIS:START:STOP:STEP" in r.stderr


def test_a_corrupted_or_malformed_checkpoint_is_refused_at_load(trained, tmp_path):
    import torch

    from gac_runtime.common.errors import PolicyError
    from gac_runtime.learning.policy import load_checkpoint

    path = trained[0]
    blob = torch.load(str(path), weights_only=True)
    edited = {**blob, "state_dict": dict(blob["state_dict"])}
    w = edited["state_dict"]["0.weight"].clone()
    w[0, 0] += 1e-3  # one weight changed, the digest kept
    edited["state_dict"]["0.weight"] = w
    torch.save(edited, tmp_path / "edited.pt")
    with pytest.raises(PolicyError, match="SHA-256"):
        load_checkpoint(tmp_path / "edited.pt")
    nan = {**blob, "state_dict": dict(blob["state_dict"])}
    nan["state_dict"]["0.bias"] = torch.full_like(blob["state_dict"]["0.bias"], float("nan"))
    torch.save(nan, tmp_path / "nan.pt")
    with pytest.raises(PolicyError, match="non-finite"):
        load_checkpoint(tmp_path / "nan.pt")
    v1 = {k: v for k, v in blob.items() if k != "weights_sha256"}
    v1["format"] = "gac-policy-1"
    torch.save(v1, tmp_path / "v1.pt")
    assert load_checkpoint(tmp_path / "v1.pt").input == blob["input"]  # the previous format is still read
    import struct
    import zipfile

    raw = bytearray(Path(path).read_bytes())  # format 2: one flipped byte anywhere in the weights is caught
    offsets = []
    for info in zipfile.ZipFile(path).infolist():  # the tensors' storages, stored uncompressed
        if "/data/" in info.filename and info.file_size > 64:
            n_name, n_extra = struct.unpack_from("<HH", raw, info.header_offset + 26)
            offsets.append(info.header_offset + 30 + n_name + n_extra + info.file_size // 2)
    assert len(offsets) >= 3
    for off in offsets:
        flipped = bytearray(raw)
        flipped[off] ^= 0x40
        (tmp_path / "flipped.pt").write_bytes(bytes(flipped))
        with pytest.raises(PolicyError):
            load_checkpoint(tmp_path / "flipped.pt")


def test_an_evaluations_workers_get_the_drivers_checkpoints_and_never_import_torch(trained):
    """torch is 1.5 s of imports a process: the driver has the checkpoints loaded and checked, and hands them to each
    worker once (evaluate's workers import no torch); without the hand-over a worker loads the file with torch."""
    from functools import partial

    from gac_runtime.apps.backends import run_jobs
    from gac_runtime.learning.policy import load_checkpoint, preload
    from probe_jobs import loads_without_torch  # (a module that imports no torch itself, as apps.evaluate)

    path, _ = trained
    ck = load_checkpoint(path)
    jobs = [{"checkpoint": str(path)}] * 2
    assert run_jobs(loads_without_torch, jobs, 1, progress=False, init=partial(preload, ck)) == [(False, 4)] * 2
    assert run_jobs(loads_without_torch, jobs, 1, progress=False) == [(True, 4)] * 2


def test_a_trial_whose_tick_fails_ends_the_study_instead_of_counting_as_a_failed_trial(trained, monkeypatch):
    """A bug is not a result: a trial ending in ``internal_error`` raises in the worker (the driver re-raises it), where
    a trial that did not insert is a row of the table."""
    from gac_runtime.apps.evaluate import _trial
    from gac_runtime.common import resources
    from gac_runtime.control.step import ControlStep

    path, _ = trained
    job = {"method": "GAC+GCEV", "task": "default", "seed": 1000, "law": "gac", "input": "gcev", "checkpoint": str(path),
           "runtime_config": str(resources.config_path("runtime.yaml")), "record_dir": None, "period_s": None}

    def buggy(self, state, t, now):
        raise FloatingPointError("overflow")

    monkeypatch.setattr(ControlStep, "control", buggy)
    with pytest.raises(RuntimeError, match=r"trial GAC\+GCEV on default seed 1000: internal error in tick \d+: "
                                           r"FloatingPointError: overflow"):
        _trial(job)
