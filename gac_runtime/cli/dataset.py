"""`gac dataset info|verify|export`: recorded demonstration datasets."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from gac_runtime.cli.common import EXIT_FAILED, EXIT_OK, fail

NAME = "dataset"
HELP = "recorded demonstration datasets"
EXAMPLE = """examples:
  gac dataset info data/default        episodes, records, outcome of each
  gac dataset verify data/default      records, robot-seq gaps, incomplete episodes, CRC failures
  gac dataset export data/default --out default.npz
  gac dataset export data/default --format lerobot --out default_lerobot     LeRobotDataset v3 (pip install '.[export]')
  gac dataset export data/default --format hdf5 --out default.hdf5           robomimic's layout
  gac dataset plot data/default/episode_0003.gacrec --out ep3.png             e_G, wrench, gains, depth, phases
  gac dataset render data/default/episode_0003.gacrec --mp4 ep3.mp4           the scene: PNG strip (+ MP4)
"""


def add_arguments(p) -> None:
    p.add_argument("action", choices=["info", "verify", "export", "plot", "render"], help="what to do")
    p.add_argument("path", help="dataset directory (or one .gacrec file; plot: the episode)")
    p.add_argument("--out", help="export: where to (default: PATH.npz, PATH_lerobot/, PATH.hdf5); plot: the PNG "
                                 "(default: the episode's name .png)")
    p.add_argument("--format", choices=["npz", "lerobot", "hdf5"], default="npz",
                   help="export: npz (every field, flat), lerobot (LeRobotDataset v3), hdf5 (robomimic) [default: npz]")
    p.add_argument("--success-only", action="store_true", help="export: successful episodes only")
    p.add_argument("--val-fraction", type=float, default=0.1, help="export (lerobot, hdf5): validation share of the "
                                                                  "episodes, split as gac train splits them [default: 0.1]")
    p.add_argument("--split-seed", type=int, default=0, help="export: the split's seed (gac train's --seed) [default: 0]")
    p.add_argument("--details", action="store_true", help="verify: per-episode details")
    p.add_argument("--skip-unreadable", action="store_true", help="export: leave out files that do not read (each "
                                                                  "named on screen) instead of stopping")
    p.add_argument("--mp4", metavar="PATH", help="render: also an MP4 of the whole episode (pip install '.[render]')")
    p.add_argument("--frames", type=int, default=6, help="render: frames in the PNG strip [default: 6]")


def run(args) -> int:
    from gac_runtime.data import dataset as D

    if args.action == "info":
        rep = D.verify(args.path)
        print(f"{args.path}: {rep['episodes']} episodes ({rep['successes']} successful, {rep['incomplete']} incomplete), "
              f"{rep['records']} records")
        for e in rep["details"]:
            if "error" in e:
                print(f"  {e['path']}: UNREADABLE: {e['error']}")
            else:
                status = ("success" if e["success"] else "failure") if e["complete"] else \
                    ("DAMAGED (its trailer does not read)" if e["trailer_damaged"] else "INCOMPLETE")
                bad = f", {e['bad_crc']} records DAMAGED (CRC)" if e["bad_crc"] else ""
                print(f"  {Path(e['path']).name}: {e['records']} records, {e['duration_s']:.2f} s, {status}{bad}")
        return EXIT_OK if not _damaged(rep) else EXIT_FAILED
    if args.action == "verify":
        rep = D.verify(args.path)
        head = {k: v for k, v in rep.items() if k != "details"}
        print(json.dumps(head | {"details": rep["details"]} if args.details else head, indent=2))
        if _damaged(rep):
            print(f"gac dataset verify: {_damaged(rep)}", file=sys.stderr)
            return EXIT_FAILED
        return EXIT_OK
    src = Path(args.path)
    if args.action == "render":
        return _render(args, src)
    if args.action == "plot":
        from gac_runtime.apps.plots import episode_plot

        if not src.is_file():
            return fail(f"dataset plot: {src} is not an episode file (give one .gacrec; `gac dataset info DIR` lists them)")
        ep = D.read_episode(src)
        if not len(ep):
            return fail(f"dataset plot: {src} holds no records")
        out = Path(args.out or src.with_suffix(".png"))
        out.parent.mkdir(parents=True, exist_ok=True)
        print(f"wrote {episode_plot(ep, out)}")
        return EXIT_OK
    if args.out:
        (Path(args.out) if args.format == "lerobot" else Path(args.out).parent).mkdir(parents=True, exist_ok=True)
    if args.format == "npz":
        out = args.out or (str(src.with_suffix(".npz")) if src.is_file() else str(src) + ".npz")
        rep = D.export_npz(args.path, out, success_only=args.success_only, skip_unreadable=args.skip_unreadable)
        _say_skipped(rep)
        print(f"exported {rep['episodes']} episodes, {rep['samples']} samples to {rep['out']}")
        return EXIT_OK
    if not 0.0 <= args.val_fraction < 1.0:
        return fail(f"--val-fraction: expected a share in [0, 1), got {args.val_fraction}")
    try:
        from gac_runtime.data import export as X

        fn = X.export_lerobot if args.format == "lerobot" else X.export_hdf5
        default = str(src.with_suffix("")) + ("_lerobot" if args.format == "lerobot" else ".hdf5")
        rep = fn(args.path, args.out or default, success_only=args.success_only, val_fraction=args.val_fraction,
                 seed=args.split_seed, skip_unreadable=args.skip_unreadable)
    except ImportError as e:
        return fail(f"--format {args.format} needs {e.name}: pip install 'gac-runtime[export]' (pyarrow, h5py)")
    _say_skipped(rep)
    print(f"exported {rep['episodes']} episodes ({rep['train']} train, {rep['validation']} validation), "
          f"{rep['samples']} samples to {rep['out']} ({args.format})")
    return EXIT_OK


def _damaged(rep: dict) -> str:
    """What is damaged in a verify report, in words ('' when nothing is)."""
    parts = [f"{rep[k]} {what}" for k, what in (("unreadable", "unreadable files"), ("damaged_trailers", "damaged trailers"),
                                                ("bad_crc", "records with a bad CRC")) if rep[k]]
    return ", ".join(parts)


def _say_skipped(rep: dict) -> None:
    for path, why in rep.get("skipped", {}).items():
        print(f"skipped {path}: {why}")


def _render(args, src: Path) -> int:
    from gac_runtime.data import dataset as D

    if not src.is_file():
        return fail(f"dataset render: {src} is not an episode file (give one .gacrec; `gac dataset info DIR` lists them)")
    if not 1 <= args.frames <= 24:
        return fail(f"--frames: expected 1..24, got {args.frames}")
    ep = D.read_episode(src)
    if not len(ep):
        return fail(f"dataset render: {src} holds no records")
    from gac_runtime.control.task import recorded_task
    from gac_runtime.emulator.render import render_episode
    from gac_runtime.model.registry import get_robot

    task = recorded_task(ep.meta)
    png = args.out or str(src.with_suffix("")) + "_scene.png"
    for p in (png, args.mp4):
        if p:
            Path(p).parent.mkdir(parents=True, exist_ok=True)
    try:
        out = render_episode(ep, task, get_robot(ep.meta.get("robot", "lrmate200id7l")), png, args.mp4, args.frames)
    except ImportError as e:
        return fail(f"--mp4 needs {e.name}: pip install 'gac-runtime[render]' (imageio, imageio-ffmpeg)")
    print(f"wrote {out['png']} ({out['frames']} frames, {out['contact_frames']} in contact)"
          + (f" and {out['mp4']}" if "mp4" in out else ""))
    return EXIT_OK
