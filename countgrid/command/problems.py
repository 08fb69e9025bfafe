"""What goes wrong composing a command's config, as the one line the user reads (exit 2) instead of Hydra's
traceback: a malformed YAML file, an option a config group does not have, a key or value the schema or the
run's own checks refuse, an override Hydra cannot read. The preflight (countgrid.command.cli) asks these
before Hydra composes, and a task's ending asks config_problem of what OmegaConf raised inside it. Like the
cli, it imports only Hydra and countgrid.config (YAML and Hydra's parts inside the functions), so a config
error ends before any heavy library is loaded."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from countgrid.command.groups import default_groups, group_options, search_repository
from countgrid.config import schema
from countgrid.errors import InputError, input_message


def yaml_message(path, error) -> str:
    """A YAML error as one line: the file, the line where the parser stopped, what it found."""
    where = getattr(error, "problem_mark", None)
    line = f", line {where.line + 1}" if where is not None else ""
    why = getattr(error, "problem", None) or str(error).strip().splitlines()[0]
    return f"{path}{line}: malformed YAML ({why})"


def yaml_problem(path: Path) -> str | None:
    import yaml

    try:
        # bytes: a file that is not text is the parser's to name (libyaml's loader: 10x faster)
        loaded = yaml.load(path.read_bytes(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except yaml.YAMLError as error:
        return yaml_message(path, error)
    if loaded is not None and not isinstance(loaded, dict):
        return f"{path}: not a config file: it holds a {type(loaded).__name__}, not keys (`key: value` lines)"
    return None


_IN_FILE = re.compile(r"^In '([^']+)': \w+ raised while composing config:\n")


def schema_problem(error: Exception) -> str | None:
    """A value or key the schema (countgrid.config.schema) refused while composing, as one line naming the key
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


_NOT_OVERRIDDEN = re.compile(r"Could not override '([^']+)'")


def optional_problem(overrides: list[str], config_name: str, cfg: DictConfig) -> str | None:
    """An option an optional config group does not have: Hydra leaves such a group out without a word, so
    `hparams=tunde` would run with none of the values a search found. (Inside Hydra's initialize context
    `cfg` was composed in.)"""
    from hydra.core.object_type import ObjectType

    optional = [g for g, is_optional in default_groups(config_name).items() if is_optional]
    for override in overrides:
        key, _, value = override.lstrip("+~").partition("=")
        if key not in optional or value in ("", "null"):
            continue
        options = sorted(search_repository(cfg).get_group_options(key, ObjectType.CONFIG))
        if value not in options:
            available = f"available: {', '.join(options)}" if options else \
                f"the config group {key} has none on the search path yet"
            return f"config error: {key}={value}: no such option; {available}"
    return None


def group_problem(error: Exception, config_name: str, overrides: list[str]) -> str | None:
    """An option a config group does not have (`gesture_pad=bse`), naming the group's options; None for any
    other composition error."""
    missing = getattr(error, "missing_cfg_file", None)
    if missing and "/" in missing:
        group, value = missing.rsplit("/", 1)
        options = getattr(error, "options", None) or group_options(group, config_name)
        return f"config error: {group}={value}: no such option; available: {', '.join(options) or 'none'}"
    found = _NOT_OVERRIDDEN.search(str(error))
    if found is None:
        return None
    key = found.group(1)
    given = next((o for o in overrides if o.lstrip("+~").split("=", 1)[0] == key), key).lstrip("+~")
    if options := group_options(key, config_name):
        return f"config error: {given}: no such option; available: {', '.join(options)}"
    if key in default_groups(config_name):  # an optional group with no file yet, e.g. hparams before a search
        return f"config error: {given}: no such option; the config group {key} has none on the search path yet"
    return None


def composition_problem(error: Exception) -> str:
    """Any other error composing the command's config, in Hydra's words on one line, without its search path."""
    text = str(error).split("\nConfig search path:")[0]
    return "config error: " + " ".join(line.strip() for line in text.splitlines() if line.strip())


def value_problem(cfg: DictConfig, config_name: str) -> str | None:
    """The run's own check of its values (config.validate), on the composed job config without its `hydra`
    node, as the task would see it: a bad value is refused here, before Hydra composes again and makes the
    run folder and its log (which the refused run would leave behind). Only the commands whose task
    validates the whole config (countgrid, countgrid-tune); what cannot be resolved outside a Hydra run
    (a ${hydra:...} value) is left to the task's own check."""
    if config_name not in ("config", "tune"):
        return None
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import open_dict

    from countgrid.config import require_study, validate

    job = cfg.copy()
    with open_dict(job):
        job.pop("hydra", None)
    HydraConfig.instance().set_config(cfg)  # the search path, as the task finds it (a cell's condition by name)
    try:
        require_study(job, OmegaConf.select(cfg, "hydra.runtime.choices", default=None) or {})
        validate(job)
    except InputError as error:
        return input_message(error)
    except Exception:  # noqa: BLE001 - e.g. a resolver of Hydra's: the task validates inside the run
        pass
    return None


def unreadable_override(args: list[str]) -> str | None:
    """The override Hydra's parser cannot read: its message quotes only the character it stopped at."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import OverrideParseException

    for arg in args:
        try:
            OverridesParser.create().parse_overrides([arg])
        except OverrideParseException as error:
            why = str(error).splitlines()[0]
            return f"config error: {arg}: not an override Hydra can read ({why}); write key=value, " \
                   "group=option or +key=value, and quote values with spaces or brackets"
    return None


def composition_error(error: Exception, broken: dict, config_name: str, overrides: list[str]) -> str | None:
    """An error composing a job's config as one line (None: Hydra's own to report): a malformed YAML file
    (`broken`: each file's problem), an unknown option or key, a defaults list or a file that is not one."""
    import yaml
    from hydra.errors import ConfigCompositionException

    if isinstance(error, yaml.YAMLError):
        name = getattr(getattr(error, "problem_mark", None), "name", None) or getattr(error, "name", None)
        return f"config error: {broken.get(name) or yaml_message(name or 'a config file', error)}"
    if isinstance(error, ConfigCompositionException):
        return group_problem(error, config_name, overrides) or schema_problem(error) or composition_problem(error)
    if isinstance(error, OSError) and "Invalid loaded object type" in str(error):  # Hydra's: a file of no keys
        return f"config error: {next((p for p in broken.values() if 'not a config file' in p), str(error))}"
    if isinstance(error, ValueError) and "defaults" in str(error):  # a defaults list that is not one
        return composition_problem(error)
    return None


def config_problem(error: Exception) -> str | None:
    """An error of OmegaConf's reading the config inside the task (a value the checks before it let through)
    as one line naming the key; None for any other error."""
    from omegaconf.errors import OmegaConfBaseException

    if not isinstance(error, OmegaConfBaseException):
        return None
    key = getattr(error, "full_key", None)
    return f"config error: {key + ': ' if key else ''}{str(error).strip().splitlines()[0]}"
