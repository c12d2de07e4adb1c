"""Install the project and its test extras into a virtualenv: `python tools/venv_install.py VENV EXTRAS`.

With uv (installed into the venv first; it resolves and unpacks in parallel) the set-up of a fresh clone takes about a
third of pip's time; uv is handed pip's own settings — its find-links (where this machine keeps the CPU torch wheel),
constraints and index — so both pick the same files. Without uv in reach, or when uv fails, pip does it. Either way
torch is pinned and checked to be a CPU build afterwards: nothing may pull a CUDA build.

uv installs without bytecode; two interpreters at once then import what the suite imports (the package, torch, Ray, ...) with
bytecode writing on, so the modules in use are compiled once, not the 16 000 files of the whole set (sympy's, pandas'
and torch's tests among them) nor again by each of the suite's first processes at once.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
from pathlib import Path

TORCH = "torch==2.13.0"


def pip_settings(python: str) -> dict[str, list[str]]:
    """pip's configured find-links, constraints, index and extra indexes (`pip config list` and PIP_* variables)."""
    out = subprocess.run([python, "-m", "pip", "config", "list"], capture_output=True, text=True).stdout
    got: dict[str, list[str]] = {}
    for line in out.splitlines():
        key, _, value = line.partition("=")
        name = key.rsplit(".", 1)[-1]
        got.setdefault(name, []).extend(shlex.split(value.strip().strip("'\"")))
    return got


def uv_args(settings: dict[str, list[str]]) -> list[str]:
    args: list[str] = ["--index-strategy", "unsafe-best-match"]  # as pip: the best version from any index
    for link in dict.fromkeys(settings.get("find-links", [])):
        if Path(link.removeprefix("file://")).exists():
            args += ["--find-links", link]
    for c in dict.fromkeys(settings.get("constraint", [])):
        if Path(c).is_file():
            args += ["--constraint", c]
    for url in settings.get("index-url", [])[:1]:
        args += ["--default-index", url]
    for url in settings.get("extra-index-url", []):
        if not url.startswith("file://") or Path(url.removeprefix("file://")).is_dir():
            args += ["--index", url]
    return args


def main(venv: str, extras: str) -> int:
    python = str(Path(venv) / "bin" / "python")
    spec = f"-e.[{extras}]"
    quiet = subprocess.DEVNULL
    rc = 1
    if subprocess.run([python, "-m", "pip", "install", "--quiet", "uv"], stdout=quiet, stderr=quiet).returncode == 0:
        cmd = [python, "-m", "uv", "pip", "install", "--quiet", "--python", python, *uv_args(pip_settings(python)), TORCH, spec]
        # uv reads no pip configuration: the settings above are passed as flags
        rc = subprocess.run(cmd, env={**os.environ, "UV_NO_CONFIG": "1"}).returncode
        if rc:
            print("venv_install: uv could not install the set; pip does it", file=sys.stderr)
    if rc:
        rc = subprocess.run([python, "-m", "pip", "install", "--quiet", TORCH]).returncode or \
             subprocess.run([python, "-m", "pip", "install", "--quiet", spec]).returncode
    if rc:
        return rc
    # the bytecode of what the suite imports, written in two interpreters at once; the first also says which torch came
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    warm = [subprocess.Popen([python, "-W", "ignore", "-c", WARM, *names], env=env, stdout=subprocess.PIPE,
                             stderr=quiet, text=True) for names in WARM_MODULES]
    outs = [p.communicate()[0] for p in warm]  # best effort: a module that does not import is skipped
    cuda = next((line[5:] for line in outs[0].splitlines() if line.startswith("cuda=")), "")
    if cuda:
        print(f"venv_install: {TORCH} came as a CUDA {cuda} build; this project needs the CPU wheel "
              "(pip install torch==2.13.0 from this machine's find-links)", file=sys.stderr)
        return 1
    return 0


# The modules the suite's processes import, imported once so that their bytecode is written (a missing extra: skipped):
# torch and its company in one interpreter, the package (every module: "gac_runtime.*") and the rest in the other
WARM_MODULES = (["torch", "torch.optim", "pandas", "pyarrow", "imageio", "pylibfranka"],
                ["gac_runtime.*", "matplotlib.pyplot", "ray", "scipy.linalg", "pytest", "xdist", "hypothesis",
                 "selenium.webdriver"])
WARM = """
import importlib, pkgutil, sys
names = []
for name in sys.argv[1:]:
    if name.endswith(".*"):
        package = importlib.import_module(name[:-2])
        names += [m.name for m in pkgutil.walk_packages(package.__path__, name[:-1]) if not m.name.endswith("__main__")]
    else:
        names.append(name)
for name in names:
    try:
        importlib.import_module(name)
    except Exception:
        pass
torch = sys.modules.get("torch")
print("cuda=" + (torch.version.cuda or "" if torch is not None else ""))
"""


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python tools/venv_install.py VENV EXTRAS  (e.g. .venv test,learning)")
    sys.exit(main(*sys.argv[1:]))
