"""Compile numba's kernels into their cache once, before many processes start: `python tools/warm_kernels.py`.

The compiled tick and the emulator's kernels take ~25 s of CPU to compile in a fresh checkout; every process that
starts before the cache is written compiles them again (the first minute of a parallel test pass: a dozen at once).
This runs one in-process episode per arm and actuation, in two processes at once (velocity laws, torque laws), so
the cache holds what the suite and `gac demo` load. numba writes each cache file whole, so two writers are safe.
"""

from __future__ import annotations

import subprocess
import sys
import time

# the in-process episodes: each compiles the kernels of its arm, law and actuation (the sim link runs the emulator's)
PARTS = {
    "velocity": [["--law", "gac"], ["--law", "cac"], ["--robot", "fr3", "--law", "gac"]],
    "torque": [["--law", "gic", "--actuation", "torque"], ["--law", "cic", "--actuation", "torque"],
               ["--robot", "fr3", "--law", "gic", "--actuation", "torque"]],
}


def run_part(name: str) -> int:
    import re
    import tempfile
    from pathlib import Path

    from gac_runtime.cli import main
    from gac_runtime.common.resources import task_path

    # the default task cut to half a second: the kernels compile before the first tick; the ticks after the bias
    # call them with the arrays a run passes
    text = re.sub(r"(?m)^time_limit_s:.*$", "time_limit_s: 0.5", task_path("default").read_text())
    with tempfile.TemporaryDirectory() as tmp:
        task = Path(tmp) / "warm.yaml"
        task.write_text(text)
        for extra in PARTS[name]:
            rc = main(["--log-level", "error", "run", "--link", "sim", "--no-gain-channel", "--quiet", "--task", str(task),
                       *extra])
            if rc == 2:  # a refusal compiled nothing; not inserted (1) or a safe stop (3) ran the kernels all the same
                print(f"warm_kernels: `gac run --link sim {' '.join(extra)}` exited {rc}", file=sys.stderr)
                return rc
    return 0


def main() -> int:
    if len(sys.argv) == 3 and sys.argv[1] == "--part" and sys.argv[2] in PARTS:
        return run_part(sys.argv[2])
    if len(sys.argv) != 1:
        print(f"usage: python tools/warm_kernels.py (got {' '.join(sys.argv[1:])!r}; --part takes {', '.join(PARTS)})",
              file=sys.stderr)
        return 2
    t = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, __file__, "--part", p], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True) for p in PARTS]
    errs = [p.communicate()[1] for p in procs]  # a safe stop's line is expected; shown only when a part failed
    rc = max(p.returncode for p in procs)
    if rc:
        sys.stderr.write("".join(errs))
    print(f"warm_kernels: numba's cache filled in {time.perf_counter() - t:.0f} s" if rc == 0 else
          "warm_kernels: a part failed (above); the kernels compile on first use instead")
    return 0  # a cold cache only costs time


if __name__ == "__main__":
    sys.exit(main())
