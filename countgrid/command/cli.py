"""How every command starts and ends. The Hydra entry points (`countgrid`, `countgrid.tune`,
`countgrid.robot`) are each one task function under `command(config_name)`, which gives them the same
start (`+study=1` quoted, the preflight of the files the command composes) and the same ending for what
goes wrong (countgrid.errors): a config error is one line (countgrid.command.problems) and exit 2, a stop
signal exit 128 + its number (finished repetitions are in the store), a failing disk or store or a dead
worker exit 1, never a traceback. The module imports only Hydra and countgrid.config: `--help` and a
config error end before any heavy library is loaded."""

from __future__ import annotations

import functools
import os
import re
import sqlite3
import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from countgrid.command import helptext
from countgrid.command.groups import search_repository
from countgrid.command.problems import (
    composition_error,
    config_problem,
    optional_problem,
    unreadable_override,
    value_problem,
    yaml_problem,
)
from countgrid.config import CONF_DIR, schema
from countgrid.errors import (
    BAD_INPUT,
    FAULT,
    InputError,
    Interrupted,
    StoreDamaged,
    WorkerDied,
    fail,
    fault_message,
    input_message,
    interrupted,
    received,
    stop_on_signals,
    worker_died,
    worker_message,
)
from countgrid.files import folder_problem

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


def multirun_first(argv: list[str]) -> list[str]:
    """Move `-m` (`--multirun`) before the overrides: Hydra's argparse takes the overrides as one list of
    positionals, so `+study=2 gesture_pad=base -m scoring.gesture_window=n,all` would end in "unrecognized
    arguments" although it names a sweep as plainly as `-m` typed first."""
    flags = [a for a in argv[1:] if a in ("-m", "--multirun")]
    if not flags:
        return argv
    return [argv[0], flags[0], *[a for a in argv[1:] if a not in ("-m", "--multirun")]]


def _roots(argv: list[str]) -> list[Path]:
    roots = [Path(CONF_DIR)]
    for arg in argv:
        if arg.startswith("hydra.searchpath="):
            roots += [Path(p.strip().strip("'\"")[len("file://"):]) for p in arg.split("=", 1)[1].strip("[]").split(",")
                      if p.strip().strip("'\"").startswith("file://")]
    return roots


def wants_help(argv: list[str]) -> bool:
    return any(a in ("--help", "-h") for a in argv) and "--hydra-help" not in argv


def app_help(cfg: DictConfig) -> str:
    """The command's --help: Hydra's help template (hydra.help.template) with its $APP_CONFIG_GROUPS and
    $CONFIG, as Hydra's app help fills them in. Hydra 1.3's own help copies the ConfigStore, with the
    countgrid schema in it, at every one of the hundred questions it asks of the config repository (about
    2 s here); one walk of the search path's groups gives the same list."""
    import string

    from hydra.core.object_type import ObjectType

    repo = search_repository(cfg)

    def groups(parent: str = "") -> list[str]:
        found = []
        for name in repo.get_group_options(parent, ObjectType.GROUP):
            group = f"{parent}/{name}" if parent else name
            if repo.get_group_options(group, ObjectType.CONFIG):
                found.append(group)
            found += groups(group)
        return found

    template = cfg.hydra.help.template  # its ${countgrid_help:...} resolved here (countgrid.command.helptext)
    listed = "".join(f"{g}: {', '.join(sorted(repo.get_group_options(g, ObjectType.CONFIG)))}\n"
                     for g in sorted(g for g in groups() if g != "hydra" and not g.startswith("hydra/"))
                     ) if "$APP_CONFIG_GROUPS" in template else ""
    job = OmegaConf.masked_copy(cfg, [k for k in cfg if k != "hydra"])
    return string.Template(template).safe_substitute(APP_CONFIG_GROUPS=listed, CONFIG=OmegaConf.to_yaml(job))


def overrides_of(argv: list[str]) -> list[str]:
    """The overrides of a command line, as Hydra's own parser splits it from its options (`--cfg job`,
    `-cn name`, `--info`, ...). Hydra's parser is not public API, but it is the one `hydra.main` parses the
    same line with: options it adds are known here. An option it does not know raises ValueError with
    argparse's one line; `--version` and the like are left to Hydra to print."""
    import contextlib
    import io

    from hydra._internal.utils import get_args_parser

    said = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(said):
        try:
            return list(get_args_parser().parse_args(argv).overrides)
        except SystemExit as stop:
            if stop.code:  # a usage error: argparse's last line names it
                raise ValueError(said.getvalue().strip().splitlines()[-1].split("error: ", 1)[-1]) from None
            return [a for a in argv if not a.startswith("-")]


def preflight(argv: list[str], config_name: str = "config", shown: list[str] | None = None) -> str | None:
    """What would stop the command inside Hydra with a traceback, as one message; None if nothing does:
    the first malformed YAML file it composes (named with its line), or an output folder it cannot
    write. A malformed file on the search path that the command does not compose is only warned about.

    Each job of a sweep composes its own files, so every value of every swept config group is composed
    once (with the first value of the other sweeps); Hydra's own composition does the rest. With `shown`,
    the command's --help (app_help) of the first job is appended to it.
    """
    import warnings

    from hydra import compose, initialize_config_dir
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import OverrideParseException

    try:
        args = overrides_of(argv)
    except ValueError as error:
        return f"error: {error}; `--help` lists the options and keys"
    try:
        overrides = OverridesParser.create().parse_overrides(args)
    except OverrideParseException:
        return unreadable_override(args)
    fixed = [o.input_line for o in overrides if not o.is_sweep_override()]
    sweeps = [[f"{o.get_key_element()}={v}" for v in o.sweep_string_iterator()]
              for o in overrides if o.is_sweep_override()]
    firsts = [values[0] for values in sweeps]
    jobs = [firsts] + [firsts[:i] + [v] + firsts[i + 1:] for i, values in enumerate(sweeps) for v in values[1:]]
    for root in _roots(argv)[1:]:
        if not root.is_dir():
            return f"config error: hydra.searchpath: {root}: no such folder; give folders of config groups as " \
                   "hydra.searchpath=[file:///absolute/folder]"
    # every file on the search path read (some 35): only where composing failed, or to warn a run of the
    # broken ones it does not use (--help shows what composes, and says nothing of the others)
    broken = functools.cache(lambda: {str(path): problem for root in _roots(argv)
                                      for path in sorted(root.rglob("*.yaml")) if (problem := yaml_problem(path))})
    multirun = any(a in ("-m", "--multirun") for a in argv)
    for job in jobs:
        try:
            with initialize_config_dir(config_dir=CONF_DIR, version_base=None), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                cfg = compose(config_name=config_name, overrides=fixed + list(job), return_hydra_config=True)
                out = Path(str(cfg.hydra.sweep.dir if multirun else cfg.hydra.run.dir))
                unknown = optional_problem(fixed + list(job), config_name, cfg)
                if shown is not None and job is jobs[0]:
                    shown.append(app_help(cfg))
            if unknown is not None:
                return unknown
            # --help shows the keys as composed; their values are the run's to check (it does not run)
            if shown is None and (bad := value_problem(cfg, config_name)) is not None:
                return bad
            if (why := folder_problem(out)) is not None:
                return f"config error: hydra.{'sweep' if multirun else 'run'}.dir = {str(out)!r} cannot be written " \
                       f"({why}); choose another folder"
        except Exception as error:  # noqa: BLE001 - what is not composition_error's is Hydra's to report
            if (problem := composition_error(error, broken(), config_name, fixed + list(job))) is not None:
                return problem
    for problem in broken().values() if shown is None else ():
        print(f"warning: {problem}; this run does not use it", file=sys.stderr)
    return None


def stored(cfg: DictConfig) -> str | None:
    return OmegaConf.select(cfg, "store", default=None)


def kept(cfg: DictConfig) -> str:
    """What a stopped or failed task keeps, for its one line."""
    if OmegaConf.select(cfg, "tune") is not None:  # countgrid.tune: the search's trials, not networks
        return "finished trials are kept in the search's storage (tune.storage)"
    store = stored(cfg)
    return f"finished networks are kept in the store (store={store})" if store else "what was written is whole"


def register(config_name: str) -> None:
    """The command's schemas and resolvers, registered where its config is composed (the command's start)
    and again where its task runs: a launcher's job (submitit, joblib) is another process, which unpickles
    the task and resolves the config there."""
    schema.register(config_name)
    helptext.register()


def command(config_name: str):
    """Make a Hydra task function (cfg -> None) into a command: call the result with no arguments."""
    def decorate(task):
        @functools.wraps(task)
        def handled(cfg: DictConfig) -> None:
            register(config_name)
            try:
                task(cfg)
            except InputError as error:
                # One clear line and a non-zero exit, not a traceback: the config is the user's interface.
                fail(input_message(error), BAD_INPUT)
            except (Interrupted, KeyboardInterrupt) as stop:
                stop = interrupted(stop, kept(cfg))
                fail(str(stop), stop.code)
            except (WorkerDied, StoreDamaged) as error:
                fail(f"error: {error}", FAULT)
            except (OSError, sqlite3.Error) as error:
                fail(fault_message(error, kept(cfg)), FAULT)
            except Exception as error:
                if (problem := config_problem(error)) is not None:
                    fail(problem, BAD_INPUT)
                if not worker_died(error):
                    raise
                if (stop := received()) is not None:
                    stop = interrupted(stop, kept(cfg))
                    fail(str(stop), stop.code)
                fail(f"error: {worker_message(error, kept(cfg))}", FAULT)

        hydra_main = hydra.main(version_base=None, config_path=CONF_DIR, config_name=config_name)(handled)

        @functools.wraps(task)
        def start() -> None:
            from countgrid.runs import provenance

            register(config_name)
            provenance.TYPED = sys.argv[1:]
            sys.argv = multirun_first(quote_study_overrides(sys.argv))
            shown = [] if wants_help(sys.argv[1:]) else None
            try:
                with stop_on_signals():
                    if (problem := preflight(sys.argv[1:], config_name, shown)) is not None:
                        fail(problem, BAD_INPUT)
                    if shown:
                        print(shown[0])
                    else:
                        hydra_main()
            except BrokenPipeError:  # e.g. `countgrid --help | head`: the reader left; no traceback (Python docs)
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
                sys.exit(FAULT)
            except KeyboardInterrupt as stop:  # before the task started (composing), or a multirun's launcher
                stop = interrupted(stop, "what finished is kept")
                fail(str(stop), stop.code)

        return start

    return decorate
