"""What a Hydra command's --help lists, from the same sources as the configuration reference
(countgrid.reference: the typed schema and the comments in conf/): the config groups that command uses,
with their options on its search path, and every key it reads with its type, its value as the command
line composes it (with no overrides: the default) and a one-line meaning.

The help template (hydra.help.template in conf/config.yaml and conf/robot_gestures.yaml) asks for them as
`${countgrid_help:groups}` and `${countgrid_help:keys}`, an OmegaConf resolver, so that Hydra's own help
and countgrid.command.cli's fast one fill in the same text. Only Hydra, OmegaConf and countgrid's config modules
are imported: --help stays clear of torch, numpy and pandas."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from countgrid.command import reference
from countgrid.config import CONF_DIR, schema

WIDTH = 110  # a meaning's longest line; the whole text is on the reference page
# The groups a command's defaults list does not name but a user chooses: a study (+study=NAME) and, with
# -m, the launcher of a multirun.
EXTRA_GROUPS = {"config": ("study", "hydra/launcher"), "tune": ("study", "hydra/launcher"), "robot_gestures": (),
                "fit": ("hydra/launcher",)}
# Nodes a study or a search writes: named once, not key by key.
SKIPPED = ("hydra", "study", "tuned")


def command_of(root: DictConfig) -> str:
    """Which root config of conf/ `root` was composed from (hydra.job.config_name: config, tune,
    robot_gestures, or another command's)."""
    name = OmegaConf.select(root, "hydra.job.config_name", default=None)
    if name:
        return str(name)
    if "robot" in root:
        return "robot_gestures"
    return "tune" if "tune" in root else "config"


def one_line(text: str) -> str:
    """A comment's first sentence or clause (cut at a '. ' or '; ' outside brackets), at most WIDTH long."""
    depth = 0
    for i, char in enumerate(text):
        depth += char in "([{"
        depth -= char in ")]}"
        if depth == 0 and char in ".;" and text[i + 1:i + 2] in (" ", "") and i >= 12 and text[i - 1] != "." \
                and not text[:i + 1].endswith(("e.g.", "i.e.")):
            text = text[:i]
            break
    return text if len(text) <= WIDTH else text[:WIDTH - 4].rsplit(" ", 1)[0] + " ..."


def comments(root: DictConfig, name: str) -> dict[str, str]:
    """Every key's documentation for this command: the run's (reference.run_comments), the search's, the
    robot's; a group's keys from the file its choice names."""
    choices = OmegaConf.select(root, "hydra.runtime.choices", default=None) or {}
    conf = Path(CONF_DIR)
    found = reference.run_comments() if name != "robot_gestures" else {}
    if name not in ("config", "tune", "robot_gestures") and (conf / f"{name}.yaml").is_file():
        found.update(reference.yaml_comments(conf / f"{name}.yaml"))  # another command's root config
    for group in ("visual", "gesture_pad"):
        path = conf / group / f"{choices.get(group)}.yaml"
        if path.is_file():
            found.update(reference.yaml_comments(path, prefix=f"{group}."))
    if name == "tune":
        found.update(reference.search_comments(str(choices.get("search") or "lr_hidden")))
    if name == "fit":
        found.update(reference.fit_comments(str(choices.get("fit") or "catalogue")))
    if name == "robot_gestures":
        found.update(reference.yaml_comments(conf / "robot_gestures.yaml"))
        robot = conf / "robot" / f"{choices.get('robot')}.yaml"
        if robot.is_file():
            found.update(reference.yaml_comments(robot, prefix="robot."))
    return found


def meaning(key: str, docs: dict[str, str]) -> str:
    """A key's comment, else that of the nearest node above it that has one (the robot's tables)."""
    if docs.get(key):
        return docs[key]
    parts = key.split(".")
    for n in range(len(parts) - 1, 0, -1):
        if docs.get(parent := ".".join(parts[:n])):
            return f"(of {parent}) {docs[parent]}"
    return ""


def _documented_below(prefix: str, docs: dict[str, str]) -> bool:
    """Whether some key below a node has a comment of its own (else the node is one row)."""
    return any(key.startswith(prefix) for key in docs)


def key_rows(root: DictConfig, name: str) -> tuple[list[tuple[str, str, str, str]], list[str]]:
    """(key, type, value, meaning) for every key the command reads, in its config's order, and the keys left
    unset (MISSING: visual=ideal's scene and camera). A mapping whose parts have no comments of their own
    (the robot's joint tables) is one row."""
    docs = comments(root, name)
    types = {key: kind for key, kind, _ in reference._leaves(schema.TuneRoot, "")}
    rows, unset = [], []

    def walk(node: DictConfig, prefix: str) -> None:
        for part in node:
            key, child = f"{prefix}{part}", node._get_node(part)
            if not prefix and part in SKIPPED:
                continue
            if child._is_missing():
                unset.append(key)
            elif isinstance(child, DictConfig) and not child._is_none() and \
                    _documented_below(key + ".", docs):
                walk(child, key + ".")
            else:
                value = reference._value(root, key)
                if isinstance(value, reference.Raw):  # an interpolation: the value it has here
                    value = OmegaConf.select(root, key)
                shown = reference._flow(value)
                rows.append((key, types.get(key) or reference._kind(value),
                             shown if len(shown) <= 40 else shown[:36] + " ...", meaning(key, docs)))

    walk(root, "")
    return rows, unset


def keys_text(root: DictConfig) -> str:
    name = command_of(root)
    rows, unset = key_rows(root, name)
    width = min(44, max(len(f"{key}={value}") for key, _, value, _ in rows) + 2)
    lines = [f"  {f'{key}={value}':<{width}} ({kind}) {one_line(doc) or '-'}" for key, kind, value, doc in rows]
    groups = sorted({".".join(key.split(".")[:2]) for key in unset})
    if groups:
        lines.append(f"  unset here, set by visual=camera: {', '.join(f'{g}.*' for g in groups)}")
    if name not in ("robot_gestures", "fit"):  # the fit runs the studies its split needs
        lines.append("  +study=NAME sets study.* (its cells, stages and claims: docs/conditions.md)")
    return "\n".join(lines)


def groups_text(root: DictConfig) -> str:
    """`group: option, option, ...` for each group the command uses, the options on its search path."""
    from hydra.core.object_type import ObjectType

    from countgrid.command.groups import default_groups, search_repository

    name = command_of(root)
    repo = search_repository(root)
    lines = []
    for group in [*default_groups(name), *EXTRA_GROUPS.get(name, ("study", "hydra/launcher"))]:
        options = sorted(repo.get_group_options(group, ObjectType.CONFIG))
        label = f"{group} (with -m)" if group == "hydra/launcher" else group
        if options:
            lines.append(f"{label}: {', '.join(options)}")
        else:
            later = ", ".join(option for option, _ in reference.OTHER_OPTIONS.get(group, []))
            lines.append(f"{label}: none on the search path yet ({later})")
    return "\n".join(lines)


def resolve(part: str, *, _root_: DictConfig) -> str:
    """The `countgrid_help` resolver: `groups` or `keys` of the config being composed. `$` is doubled: the
    text goes through Hydra's help template (string.Template)."""
    text = {"groups": groups_text, "keys": keys_text}[part](_root_)
    return text.replace("$", "$$")


def register() -> None:
    """Make `${countgrid_help:groups}` and `${countgrid_help:keys}` (conf/hydra/help) resolve: called by
    countgrid.command.cli.command before Hydra composes, never on import."""
    OmegaConf.register_new_resolver("countgrid_help", resolve, replace=True)
