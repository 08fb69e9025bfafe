"""How every command starts and ends. The Hydra entry points (`countgrid`, `countgrid.tune`,
`countgrid.robot`) are each one task function under `command(config_name)`, which gives them the same
start (`+study=1` quoted, the preflight of the files the command composes) and the same ending for what
goes wrong: a config error is one line and exit 2, an interruption exit 130 (finished repetitions are
in the store), a failing disk or store exit 1, never a traceback."""

from __future__ import annotations

import dataclasses
import functools
import os
import re
import sqlite3
import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from countgrid import schema
from countgrid.config import CONF_DIR, ConfigError
from countgrid.runner import Interrupted

_GROUP_OVERRIDE = re.compile(r"^(\+{0,2}study)=([0-9][0-9,]*)$")


def quote_study_overrides(argv: list[str]) -> list[str]:
    """Turn `+study=1` into `+study='1'`.

    Hydra's override grammar reads a bare 1 as an int and refuses it as a config-group choice
    ("Config group override must be a string or a list. Got int"); quoting keeps the documented
    command working as typed. Comma lists (multirun) are quoted element by element.
    """
    fixed = []
    for arg in argv:
        m = _GROUP_OVERRIDE.match(arg)
        if m:
            values = ",".join(f"'{v}'" for v in m.group(2).split(",") if v)
            arg = f"{m.group(1)}={values}"
        fixed.append(arg)
    return fixed


def _yaml_problem(path: Path) -> str | None:
    import yaml

    try:
        yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        where = getattr(error, "problem_mark", None)
        line = f", line {where.line + 1}" if where is not None else ""
        return f"{path}{line}: malformed YAML ({getattr(error, 'problem', None) or error})"
    return None


def _roots(argv: list[str]) -> list[Path]:
    roots = [Path(CONF_DIR)]
    for arg in argv:
        if arg.startswith("hydra.searchpath="):
            roots += [Path(p.strip().strip("'\"")[len("file://"):]) for p in arg.split("=", 1)[1].strip("[]").split(",")
                      if p.strip().strip("'\"").startswith("file://")]
    return roots


def _writable(folder: Path) -> bool:
    """Whether a folder could be made and written: its nearest existing ancestor is writable."""
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return folder.is_dir() and os.access(folder, os.W_OK)


_IN_FILE = re.compile(r"^In '([^']+)': \w+ raised while composing config:\n")


def schema_problem(error: Exception) -> str | None:
    """A value or key the schema (countgrid.schema) refused while composing, as one line naming the key
    (and the file it came from); None for any other composition error."""
    from omegaconf.errors import OmegaConfBaseException

    cause = error.__cause__ if isinstance(error.__cause__, OmegaConfBaseException) else None
    text = str(cause) if cause is not None else str(error)
    found = _IN_FILE.match(text)
    text = text[found.end():] if found else text
    key = re.search(r"^\s*full_key: (\S+)$", text, re.M)
    if key is None:
        return None
    where = f" (in {found.group(1)}.yaml)" if found else ""
    problem = text.splitlines()[0].rstrip(".").replace(
        "Invalid value assigned: AnyNode is not a ListConfig, list or tuple", "a list is expected, e.g. [a, b]")
    known = re.search(r"^\s*(?:reference_type|object_type)=(\w+)", text, re.M)
    allowed = ""
    if "not in" in problem and known and dataclasses.is_dataclass(node := getattr(schema, known.group(1), None)):
        allowed = "; allowed keys: " + ", ".join(f.name for f in dataclasses.fields(node))
    return f"config error: {key.group(1)}{where}: {problem}{allowed}"


def preflight(argv: list[str], config_name: str = "config") -> str | None:
    """What would stop the command inside Hydra with a traceback, as one message; None if nothing does:
    the first malformed YAML file it composes (named with its line), or an output folder it cannot
    write. A malformed file on the search path that the command does not compose is only warned about.

    Each job of a sweep composes its own files, so every value of every swept config group is composed
    once (with the first value of the other sweeps); Hydra's own composition does the rest.
    """
    import warnings

    import yaml
    from hydra import compose, initialize_config_dir
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import ConfigCompositionException

    args = [a for a in argv if not a.startswith("-")]
    try:
        overrides = OverridesParser.create().parse_overrides(args)
    except Exception:  # noqa: BLE001 - not ours to word: Hydra reports a malformed override itself
        return None
    fixed = [o.input_line for o in overrides if not o.is_sweep_override()]
    sweeps = [[f"{o.get_key_element()}={v}" for v in o.sweep_string_iterator()]
              for o in overrides if o.is_sweep_override()]
    firsts = [values[0] for values in sweeps]
    jobs = [firsts] + [firsts[:i] + [v] + firsts[i + 1:] for i, values in enumerate(sweeps) for v in values[1:]]
    broken = {str(path): problem for root in _roots(argv) for path in sorted(root.rglob("*.yaml"))
              if (problem := _yaml_problem(path))}
    multirun = any(a in ("-m", "--multirun") for a in argv)
    for job in jobs:
        try:
            with initialize_config_dir(config_dir=CONF_DIR, version_base=None), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                cfg = compose(config_name=config_name, overrides=fixed + list(job), return_hydra_config=True)
                out = Path(str(cfg.hydra.sweep.dir if multirun else cfg.hydra.run.dir))
            if not _writable(out):
                return f"config error: hydra.{'sweep' if multirun else 'run'}.dir = {str(out)!r} cannot be written " \
                       "(a read-only or missing place); choose another folder"
        except yaml.YAMLError as error:
            mark = getattr(error, "problem_mark", None)
            name = getattr(mark, "name", None)
            return f"config error: {broken.get(name) or error}"
        except ConfigCompositionException as error:
            if (problem := schema_problem(error)) is not None:
                return problem
        except Exception:  # noqa: BLE001 - any other composition error is Hydra's to report, as it does
            continue
    for problem in broken.values():
        print(f"warning: {problem}; this run does not use it", file=sys.stderr)
    return None


def command(config_name: str):
    """Make a Hydra task function (cfg -> None) into a command: call the result with no arguments."""
    def decorate(task):
        @functools.wraps(task)
        def handled(cfg: DictConfig) -> None:
            try:
                task(cfg)
            except ConfigError as error:
                # One clear line and a non-zero exit, not a traceback: the config is the user's interface.
                print(error, file=sys.stderr)
                sys.exit(2)
            except Interrupted as stop:
                print(stop, file=sys.stderr)
                sys.exit(130)
            except (OSError, sqlite3.Error) as error:
                # e.g. a disk that filled up while writing: every file is written whole or not at all, and
                # finished repetitions are in the store
                store = OmegaConf.select(cfg, "store", default=None)
                kept = f"finished repetitions are kept in the store (store={store}): " if store else ""
                print(f"error: {error}; {kept}free the space or choose another place and rerun the same command",
                      file=sys.stderr)
                sys.exit(1)

        hydra_main = hydra.main(version_base=None, config_path=CONF_DIR, config_name=config_name)(handled)

        @functools.wraps(task)
        def start() -> None:
            sys.argv = quote_study_overrides(sys.argv)
            if (problem := preflight(sys.argv[1:], config_name)) is not None:
                print(problem, file=sys.stderr)
                sys.exit(2)
            try:
                hydra_main()
            except BrokenPipeError:  # e.g. `countgrid --help | head`: the reader left; no traceback (Python docs)
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
                sys.exit(1)

        return start

    return decorate
