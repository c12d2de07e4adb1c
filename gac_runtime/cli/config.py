"""`gac config check|dump`: validate a YAML file against its schema; write the shipped files out to edit."""

from __future__ import annotations

from gac_runtime.cli.common import EXIT_OK

NAME = "config"
HELP = "configuration files: check one, or dump the shipped ones to edit"
EXAMPLE = """examples:
  gac config dump my_configs                       runtime.yaml, emulator.yaml, ..., tasks/*.yaml into my_configs/
  gac config check my_configs/runtime.yaml --show   valid? and every default filled in
  gac config check my_configs/tasks/mine.yaml --schema task
"""


def _schemas() -> dict:
    from gac_runtime.apps.freespace import DemoConfig
    from gac_runtime.apps.teleop import TeleopConfig
    from gac_runtime.control.task import TaskConfig
    from gac_runtime.emulator.server import EmulatorProcessConfig
    from gac_runtime.runtime.config import RunConfig

    return {"freespace": DemoConfig, "run": RunConfig, "emulator": EmulatorProcessConfig, "task": TaskConfig, "teleop": TeleopConfig}


def add_arguments(p) -> None:
    sub = p.add_subparsers(dest="config_command", metavar="ACTION", required=True)
    c = sub.add_parser("check", help="validate a YAML file against its schema", formatter_class=p.formatter_class)
    c.add_argument("path", help="the YAML file")
    c.add_argument("--schema", default="run", choices=["run", "emulator", "task", "teleop", "freespace"], help="which schema")
    c.add_argument("--show", action="store_true", help="print the config with every default filled in")
    d = sub.add_parser("dump", help="write the shipped configs and tasks into DIR (existing files are kept)",
                       formatter_class=p.formatter_class)
    d.add_argument("dir", help="where to write them")


def run(args) -> int:
    from gac_runtime.common.config import load, to_dict

    if args.config_command == "dump":
        from gac_runtime.common import resources

        written = resources.dump(args.dir)
        for w in written:
            print(w)
        print(f"{len(written)} files written to {args.dir} (existing files kept)")
        return EXIT_OK
    schema = _schemas()[args.schema]
    cfg = load(args.path, schema)
    print(f"{args.path}: valid {schema.__name__}")
    if args.show:
        import yaml

        print(yaml.safe_dump(to_dict(cfg), sort_keys=False))
    return EXIT_OK
