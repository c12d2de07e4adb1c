"""Jobs for a test's pool workers, in a module that imports nothing heavy (a worker imports the module of its job)."""


def loads_without_torch(job: dict) -> tuple[bool, int]:
    """Whether loading the job's checkpoint had torch imported in this worker, and its layer count."""
    import sys

    from gac_runtime.learning.policy import load_checkpoint

    ck = load_checkpoint(job["checkpoint"])
    return "torch" in sys.modules, len(ck.weights)


def sleeps(job: dict) -> int:
    """A job that takes ``job["s"]`` seconds."""
    import time

    time.sleep(job["s"])
    return 0
