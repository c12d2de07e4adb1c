"""`gac demo`: start the emulator (realtime) and the runtime against it, as two processes, and report.

The same two commands a user types in two terminals (README): ``gac emulator ...`` and ``gac run ...``.
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path

from gac_runtime.apps.procs import free_loopback_host, free_udp_port, gac_command
from gac_runtime.common.timing import KERNELS_COMPILING, notice_if_slow
from gac_runtime.robots.registry import get_link


def run_two_processes(
    task: str,
    runtime_config: str,
    emulator_config: str,
    law: str | None,
    out: Callable[[str], None],
    mode: str = "realtime",
    extra_run_args: tuple[str, ...] = (),
    link_timeout_cycles: int | None = None,
    link: str = "gac",
    gain_port: int | None = None,
    robot: str | None = None,
) -> tuple[int, dict | None, dict | None]:
    """Start emulator + runtime; stream the runtime's stdout lines to ``out``; return (rc, run, emulator summaries).

    ``link``: a link with an emulator side (robots/registry.py), run with its ``demo_ft`` source (stream-motion: the
    sensor as an ATI Net F/T box, as on a real cell). ``gain_port``: the runtime's gain channel there (None:
    off; the demo's gains come from the schedule). ``robot``: the arm model (None: the configs'); a link whose robot
    always listens on one port (FCI) gets a loopback address of its own, and the law its cycle (FCI: 1 ms).
    """
    port = free_udp_port()
    kind = get_link(link)
    emu_link, run_link = ["--protocol", kind.name], ["--link", kind.name]
    if robot is not None:
        emu_link += ["--robot", robot]
        run_link += ["--robot", robot]
    where = ["--port", str(port)]
    if kind.fixed_port:  # a robot on its one port (FCI: 1337): an address of its own
        where = ["--host", free_loopback_host(kind.fixed_port)]
    if kind.period_s is not None:  # the robot's own cycle (FCI: 1 ms): the law's, and the timeouts counted in it
        run_link += ["--period", f"{kind.period_s:g}"]
        if link_timeout_cycles:
            link_timeout_cycles = int(round(link_timeout_cycles * 0.008 / kind.period_s))
    if kind.demo_ft == "rdt":  # the sensor as a Net F/T box beside the arm, as on a real cell
        ft_port = free_udp_port()
        emu_link += ["--ft", "rdt", "--ft-port", str(ft_port)]
        run_link += ["--ft", "rdt", "--ft-port", str(ft_port)]
        if link_timeout_cycles:
            run_link += ["--set", f"link.ft.timeout_s={link_timeout_cycles * 0.008:g}"]
    with tempfile.TemporaryDirectory(prefix="gac_demo_") as tmp:
        emu_json = Path(tmp) / "emulator.json"
        run_json = Path(tmp) / "run.json"
        timeouts_emu = ([] if not link_timeout_cycles else ["--set", f"fci.missed_for_reflex={link_timeout_cycles}"]
                        if kind.name == "franka" else ["--watchdog-cycles", str(link_timeout_cycles)])
        timeouts_run = ["--stale-ticks", str(link_timeout_cycles)] if link_timeout_cycles else []
        emu = subprocess.Popen(
            gac_command("--log-level", "warning", "emulator", "--config", emulator_config, "--task", task, "--mode", mode,
                        *where, "--sessions", "1", "--summary-json", str(emu_json), *timeouts_emu, *emu_link),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        with notice_if_slow(3.0, lambda: out(f"({KERNELS_COMPILING})")):  # bound in ~1 s once the cache holds them
            emu.stdout.readline()  # "gac emulator: ... on ..." once it is bound (or nothing: it failed, said on stderr)
        run_args = ["--log-level", "warning", "run", "--config", runtime_config, "--task", task, *where,
                    "--summary-json", str(run_json), *timeouts_run, *run_link, *extra_run_args,
                    *(["--gain-port", str(gain_port)] if gain_port is not None else ["--no-gain-channel"])]
        if law:
            run_args += ["--law", law]
        try:
            run = subprocess.Popen(gac_command(*run_args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                   env={**os.environ, "PYTHONUNBUFFERED": "1"})
            assert run.stdout is not None
            for line in run.stdout:
                out(line.rstrip("\n"))
            rc = run.wait()
            err = run.stderr.read() if run.stderr else ""
            if err.strip():
                out(err.rstrip("\n"))
        finally:
            try:
                emu.wait(timeout=10)
            except subprocess.TimeoutExpired:
                emu.terminate()
                emu.wait(timeout=5)
        run_summary = json.loads(run_json.read_text()) if run_json.exists() else None
        emu_summary = json.loads(emu_json.read_text()) if emu_json.exists() else None
        if (emu.returncode not in (0, None) or rc != 0) and emu.stderr is not None:  # what the robot said of it
            out(emu.stderr.read().rstrip("\n"))
        return rc, run_summary, emu_summary
