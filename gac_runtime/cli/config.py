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


def _detect(path: str) -> str:
    """The schema a file is for: the one whose top-level keys hold all of the file's (several: the best cover)."""
    import dataclasses

    import yaml

    from gac_runtime.common.errors import ConfigError

    try:
        data = yaml.safe_load(open(path, encoding="utf-8"))
    except OSError as e:
        raise ConfigError(path, "", f"cannot read it ({e.strerror})") from None
    except yaml.YAMLError as e:
        raise ConfigError(path, "", f"not YAML: {str(e).splitlines()[0]}") from None
    if not isinstance(data, dict) or not data:
        raise ConfigError(path, "", "expected a mapping of keys at the top level")
    keys = set(data)
    fits = []  # schemas whose keys hold the file's and whose required keys the file has: the most specific first
    for name, schema in _schemas().items():
        fields = dataclasses.fields(schema)
        required = {f.name for f in fields if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING}
        if keys <= {f.name for f in fields} and required <= keys:
            fits.append((len(required), name))
    if not fits:
        raise ConfigError(path, "", f"its keys {sorted(keys)} fit no schema; give --schema (run, emulator, task, teleop, "
                                    "freespace)")
    fits.sort(reverse=True)
    if len(fits) > 1 and fits[0][0] == fits[1][0]:
        raise ConfigError(path, "", f"its keys {sorted(keys)} fit {fits[0][1]} and {fits[1][1]} alike; give --schema")
    return fits[0][1]


def add_arguments(p) -> None:
    sub = p.add_subparsers(dest="config_command", metavar="ACTION", required=True)
    c = sub.add_parser("check", help="validate a YAML file against its schema", formatter_class=p.formatter_class)
    c.add_argument("path", help="the YAML file")
    c.add_argument("--schema", default="auto", choices=["auto", "run", "emulator", "task", "teleop", "freespace"],
                   help="which schema (auto: the one whose keys the file's top-level keys belong to)")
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
    name = _detect(args.path) if args.schema == "auto" else args.schema
    schema = _schemas()[name]
    cfg = load(args.path, schema)
    print(f"{args.path}: valid {schema.__name__} ({name}{', detected' if args.schema == 'auto' else ''})")
    if args.show:
        import yaml

        print(yaml.safe_dump(to_dict(cfg), sort_keys=False))
    return EXIT_OK
