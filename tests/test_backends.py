"""`gac eval` and `gac collect` on Ray (`--backend ray [--address A]`): the same results as the local pool, on a
real local Ray instance (`ray start --head`), and the files a job needs shipped to the node that runs it."""

import json
import os
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from gac_runtime.apps.backends import _remote_call, materialize
from gac_runtime.data.dataset import Dataset

from conftest import ENV as BASE_ENV, gac as run_gac, gac_here

ray = pytest.importorskip("ray", reason="the [ray] extra is not installed")
ENV = dict(BASE_ENV)  # this module's copy: the Ray token's path goes in


def gac(*args, timeout=300):
    return run_gac(*args, timeout=timeout, log_level="error", env=ENV)  # this module's ENV: the Ray token's path


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A Ray head on this machine, as `ray start --head` starts one for a cluster, with token authentication where
    this Ray has it (the default for `ray start` since Ray 2.5x: a token file every node and client is given, here
    through RAY_AUTH_TOKEN_PATH in the env of every process the tests start); stopped afterwards."""
    ray_bin = str(Path(sys.executable).with_name("ray"))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    token = tmp_path_factory.mktemp("ray") / "auth_token"
    token.write_text(secrets.token_hex(32))
    token.chmod(0o600)
    ENV["RAY_AUTH_TOKEN_PATH"] = str(token)
    # a temp dir of its own (short: Ray's socket paths must stay under 108 bytes), so that the teardown stops this
    # head's processes only: `ray stop` would stop every Ray on the machine, another pytest worker's head included
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")
    r = subprocess.run([ray_bin, "start", "--head", "--port", str(port), "--num-cpus", "2", "--include-dashboard", "false",
                        "--disable-usage-stats", "--temp-dir", temp], capture_output=True, text=True, timeout=120, env=ENV)
    assert r.returncode == 0, r.stderr
    try:
        yield f"127.0.0.1:{port}"
    finally:
        _stop_processes_mentioning(temp)
        ENV.pop("RAY_AUTH_TOKEN_PATH", None)
        shutil.rmtree(temp, ignore_errors=True)


def _stop_processes_mentioning(text: str, grace_s: float = 5.0) -> None:
    """SIGTERM, then SIGKILL, every process whose command line holds ``text`` (Linux /proc)."""
    import signal
    import time

    def pids():
        out = []
        for d in Path("/proc").iterdir():
            if d.name.isdigit() and int(d.name) != os.getpid():
                try:
                    if text.encode() in (d / "cmdline").read_bytes():
                        out.append(int(d.name))
                except OSError:
                    pass
        return out

    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in pids():
            try:
                os.kill(pid, sig)
            except OSError:
                pass
        end = time.monotonic() + grace_s
        while pids() and time.monotonic() < end:
            time.sleep(0.1)


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    """An untrained GAC+GCEV checkpoint: what it does matters less than that both backends see it do the same."""
    import torch

    from gac_runtime.core.mapping import ActionMapping
    from gac_runtime.learning.policy import save_checkpoint
    from gac_runtime.learning.train import build_mlp

    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("ck") / "gac_gcev.pt"
    save_checkpoint(path, build_mlp((32, 32)), "gcev", "gac", (32, 32), ActionMapping(), {})
    return path


@pytest.mark.slow
@pytest.mark.long(20)
def test_eval_on_ray_gives_the_local_pools_results(cluster, policy, tmp_path):
    common = ("eval", "--policy", str(policy), "--tasks", "default,case1", "--trials", "2", "--workers", "2")
    local = gac(*common, "--plot", str(tmp_path / "l.png"), "--summary-json", str(tmp_path / "l.json"))
    assert local.returncode == 0, local.stderr
    on_ray = gac(*common, "--plot", str(tmp_path / "r.png"), "--summary-json", str(tmp_path / "r.json"),
                 "--backend", "ray", "--address", cluster)
    assert on_ray.returncode == 0, on_ray.stderr
    a, b = (json.loads((tmp_path / f).read_text()) for f in ("l.json", "r.json"))
    assert a["backend"] == "local" and b["backend"] == "ray"
    assert len(a["details"]) == 4 and a["details"] == b["details"]  # every trial, to the last digit
    assert a["results"] == b["results"]


@pytest.mark.slow
@pytest.mark.long(18)
def test_collect_on_ray_gives_the_same_episodes_and_seeds(cluster, tmp_path):
    def run(out, *extra):
        r = gac("collect", "--episodes", "4", "--workers", "2", "--out", str(out), "--summary-json", str(out) + ".json", *extra)
        assert r.returncode == 0, r.stderr
        return json.loads(Path(str(out) + ".json").read_text()), list(Dataset(out).episodes())

    (sa, ea), (sb, eb) = run(tmp_path / "local"), run(tmp_path / "ray", "--backend", "ray", "--address", cluster)
    assert sa["episodes"] == sb["episodes"] == 4 and sa["incomplete"] == sb["incomplete"] == 0 and sb["backend"] == "ray"

    def key(ep):
        return int(ep.meta["worker"]), int(ep.meta["episode_index"])

    assert sorted(map(key, ea)) == sorted(map(key, eb)) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    for x, y in zip(sorted(ea, key=key), sorted(eb, key=key)):
        assert x.meta["seed"] == y.meta["seed"]  # worker w: seed + 1000 w, on both backends
        np.testing.assert_allclose(x.records["q"][0], y.records["q"][0], atol=1e-9)  # the same seeded start
        assert x.success == y.success


def test_a_local_pools_workers_run_in_the_drivers_folder_environment_and_path(tmp_path, monkeypatch):
    """The local pool's workers are forked from a fork server started once per driver, which preloaded the trials'
    modules (apps/pool_preload.py); each pool's workers still run in the driver's folder, environment and module path of
    the moment the pool starts, as spawned interpreters did (the second pool's job is in a module only a path added
    after the server started has), and are born ignoring Ctrl-C."""
    from gac_runtime.apps.backends import run_jobs

    for name in ("one", "two"):  # the second pool's workers come from the same fork server
        mods = tmp_path / name / "mods"
        mods.mkdir(parents=True)
        (mods / f"probe_{name}.py").write_text(
            "import os, signal, sys\n"
            "def where(job):\n"
            "    return (job['i'], os.getcwd(), os.environ.get('GAC_PROBE'), 'gac_runtime.apps.pool_preload' in sys.modules,\n"
            "            signal.getsignal(signal.SIGINT) == signal.SIG_IGN)\n")
        monkeypatch.syspath_prepend(str(mods))
        monkeypatch.chdir(tmp_path / name)
        monkeypatch.setenv("GAC_PROBE", name)
        where = __import__(f"probe_{name}").where
        got = run_jobs(where, [{"i": i} for i in range(4)], 2, progress=False)
        assert sorted(r[0] for r in got) == [0, 1, 2, 3]
        assert {r[1:] for r in got} == {(str(tmp_path / name), name, True, True)}, got


def test_a_job_finds_its_shipped_files_on_the_node(tmp_path, monkeypatch):
    """A node without the driver's files: the checkpoint comes as bytes and is written into the node's cache."""
    monkeypatch.setenv("GAC_RAY_CACHE", str(tmp_path / "cache"))
    data = os.urandom(1000)
    import hashlib

    digest = hashlib.sha256(data).hexdigest()
    job = {"checkpoint": "/driver/only/gac_gcev.pt", "seed": 3}
    seen = _remote_call(lambda j: (j["checkpoint"], Path(j["checkpoint"]).read_bytes(), j["seed"]), job,
                        {"checkpoint": ("gac_gcev.pt", digest, data)})
    assert seen[0] == str(tmp_path / "cache" / digest / "gac_gcev.pt") and seen[1] == data and seen[2] == 3
    assert job["checkpoint"] == "/driver/only/gac_gcev.pt"  # the driver's job is left as it was
    assert materialize("gac_gcev.pt", digest, b"ignored") == seen[0]  # written once: the cache is by content


@pytest.mark.slow
def test_backend_mistakes_are_one_line(policy, tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        closed = s.getsockname()[1]
    for args, want in ((("--address", "127.0.0.1:6379"), "only with --backend ray"),
                       (("--backend", "ray", "--address", f"127.0.0.1:{closed}"), "no Ray cluster answers"),
                       (("--backend", "ray", "--address", "nonsense"), "expected HOST:PORT"),
                       (("--backend", "spark"), "invalid choice")):
        r = gac_here("--log-level", "error", "eval", "--policy", str(policy), "--tasks", "default", "--trials", "1", *args)
        assert r.returncode == 2 and want in r.stderr and "Traceback" not in r.stderr, (args, r.stderr)


@pytest.mark.slow
def test_joining_a_token_cluster_without_its_token_is_one_line(cluster, policy, tmp_path):
    env = {k: v for k, v in ENV.items() if not k.startswith("RAY_AUTH")}
    env["HOME"] = str(tmp_path)  # no ~/.ray/auth_token either
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "--log-level", "error", "eval", "--policy", str(policy),
                        "--tasks", "default", "--trials", "1", "--workers", "1", "--backend", "ray", "--address", cluster],
                       capture_output=True, text=True, timeout=180, env=env)
    if "token" not in r.stderr and r.returncode == 0:
        pytest.skip("this Ray has no token authentication")
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith("gac: error: --address: cannot join a Ray cluster") and "RAY_AUTH_TOKEN_PATH" in lines[0]
