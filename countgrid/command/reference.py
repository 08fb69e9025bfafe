"""The configuration reference page (docs/reference/config.md), generated from the typed schema
(countgrid/config/schema.py), the defaults Hydra composes from conf/config.yaml, and the comments beside each key
in conf/ (or, for keys a study file sets, beside the field in schema.py).

`python -m countgrid.reference` rewrites the page; `--check` exits 1 when the page differs from what the
schema and conf/ give now (tests/test_docs.py runs the same comparison), so a key added to the schema
without regenerating the page fails the tests.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import re
import sys
import typing
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from countgrid.config import CONF_DIR, schema
from countgrid.paths import PACKAGE

PAGE = PACKAGE.parent / "docs" / "reference" / "config.md"
_KEY = re.compile(r"^(?P<indent> *)(?P<key>[A-Za-z_][\w]*):(?P<rest>.*)$")
_COMMENT = re.compile(r"^(?P<indent> *)#\s?(?P<text>.*)$")


def _split_comment(rest: str) -> tuple[str, str]:
    """A YAML line's value and its trailing comment (a '#' outside quotes, after a space)."""
    quote = None
    for i, char in enumerate(rest):
        if quote:
            quote = None if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char == "#" and (i == 0 or rest[i - 1] in " \t"):
            return rest[:i].strip(), rest[i + 1:].strip()
    return rest.strip(), ""


def _header_length(lines: list[str]) -> int:
    """The lines of a file's header: the comment block it opens with (what the file is, never a key's)."""
    n = 0
    while n < len(lines) and _COMMENT.match(lines[n]):
        n += 1
    return n


def yaml_comments(path: Path, prefix: str = "") -> dict[str, str]:
    """Each key's documentation in a YAML file of conf/: the comment block right above it, its trailing
    comment and the comment lines that continue it (indented past the key), as one text. The file's
    header (the comment block it opens with) belongs to no key."""
    comments: dict[str, str] = {}
    stack: list[tuple[int, str]] = []
    above: list[str] = []
    current: tuple[str, int] | None = None  # the key whose trailing comment may continue, and the
    # column a continuing comment line starts at or after (deeper than the key)
    lines = path.read_text().splitlines()
    for line in lines[_header_length(lines):]:
        comment = _COMMENT.match(line)
        if comment:
            if current and len(comment["indent"]) >= current[1]:
                comments[current[0]] = f"{comments[current[0]]} {comment['text'].strip()}".strip()
            else:
                current = None
                above.append(comment["text"].strip())
            continue
        match = _KEY.match(line)
        if not match:
            above, current = [], None
            continue
        indent = len(match["indent"])
        while stack and stack[-1][0] >= indent:
            stack.pop()
        key = ".".join([name for _, name in stack] + [match["key"]])
        stack.append((indent, match["key"]))
        _, trailing = _split_comment(match["rest"])
        text = " ".join(part for part in (" ".join(above), trailing) if part)
        if text:
            comments[prefix + key] = text
        above = []
        current = (prefix + key, indent + 1) if trailing else None
    return comments


def _field_comments(cls: type) -> dict[str, str]:
    """The trailing comments of a dataclass's fields in schema.py's source, inherited ones included."""
    comments = {}
    for base in reversed([c for c in cls.__mro__ if dataclasses.is_dataclass(c)]):
        for line in inspect.getsource(base).splitlines():
            match = re.match(r"^\s+(\w+):[^#]*#\s*(.*)$", line)
            if match:
                comments[match[1]] = match[2].strip()
    return comments


def _type_name(hint) -> str:
    if hint is typing.Any:
        return "any"
    if isinstance(hint, type) and not typing.get_args(hint):
        return hint.__name__
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Union and type(None) in args:
        return " | ".join(_type_name(arg) for arg in args if arg is not type(None)) + " | null"
    return f"{origin.__name__}[{', '.join(_type_name(arg) for arg in args)}]"


def _leaves(cls: type, prefix: str) -> list[tuple[str, str, type]]:
    """(key, type, the dataclass declaring it) for every leaf field below a schema node."""
    rows = []
    hints = typing.get_type_hints(cls)
    for field in dataclasses.fields(cls):
        hint = hints[field.name]
        inner = [arg for arg in typing.get_args(hint) if arg is not type(None)] or [hint]
        if dataclasses.is_dataclass(inner[0]) and len(inner) == 1:
            rows += _leaves(inner[0], f"{prefix}{field.name}.")
        else:
            rows.append((f"{prefix}{field.name}", _type_name(hint), cls))
    return rows


def _value(node, key: str):
    """A key's default as composed; an interpolation as written (`${countgrid_cpus:}`: the value depends on
    the machine, the page must not)."""
    parent, _, name = key.rpartition(".")
    holder = OmegaConf.select(node, parent, default=None, throw_on_missing=False) if parent else node
    if OmegaConf.is_config(holder) and name in holder and OmegaConf.is_interpolation(holder, name):
        return Raw(holder._get_node(name)._value())
    value = OmegaConf.select(node, key, default="(unset)", throw_on_missing=False)
    if OmegaConf.is_config(value):
        value = OmegaConf.to_container(value, resolve=False)
    return value


class Raw(str):
    """A value shown as written (an interpolation)."""


def _flow(value) -> str:
    if isinstance(value, Raw):
        return str(value)
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_flow(item) for item in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{name}: {_flow(item)}" for name, item in value.items()) + "}"
    return "''" if value == "" else str(value)


def _show(value) -> str:
    return "(unset)" if value == "(unset)" else f"`{_flow(value)}`"


UNDOCUMENTED = "**undocumented**"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _table(rows: list[tuple[str, str, str, str]]) -> list[str]:
    lines = ["| key | type | default | documentation |", "|---|---|---|---|"]
    lines += [f"| `{key}` | {_cell(kind)} | {_cell(default)} | {_cell(doc) or UNDOCUMENTED} |"
              for key, kind, default, doc in rows]
    return lines


def _composed():
    from hydra import compose, initialize_config_dir

    schema.register("tune", "fit")
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        return compose(config_name="config"), compose(config_name="tune"), compose(config_name="fit")


def _opening(path: Path) -> str:
    """The first sentence of a file's header (its opening comment block, without `@package`)."""
    lines = path.read_text().splitlines()
    block = [_COMMENT.match(line)["text"].strip() for line in lines[:_header_length(lines)]]
    text = " ".join(line for line in block if not line.startswith("@package"))
    end = re.search(r"(?<!e\.g)\.(\s|$)", text)
    return text[:end.start() + 1] if end else text


def _group_files(group: str) -> list[tuple[str, str]]:
    """Each option of a config group (a file of conf/<group>/) and the first sentence of its file's header."""
    return [(path.stem, _opening(path)) for path in sorted((Path(CONF_DIR) / group).glob("*.yaml"))]


GROUPS = ("condition", "gesture_pad", "visual", "parallel", "reading", "hparams", "study", "pretrain", "debug",
          "words", "search", "fit", "robot", "hydra/launcher")
# Options a search or a plugin provides, not a file of conf/: what each is.
OTHER_OPTIONS = {
    "hparams": [("tuned", "what `python -m countgrid.tune` found per cell (sweeps/hparams/tuned.yaml, written by "
                 "a search; none until one has run)."),
                ("tuned_shared", "the one choice a search with tune.rule=shared found "
                 "(sweeps/hparams/tuned_shared.yaml).")],
    "hydra/launcher": [("basic", "Hydra's default: a multirun's jobs one after another in this process."),
                       ("joblib", "the jobs side by side in local worker processes (hydra-joblib-launcher; "
                        "then set n_jobs=1)."),
                       ("submitit_local", "each job in a fresh local process (hydra-submitit-launcher)."),
                       ("submitit_slurm", "submitit's SLURM launcher as it ships; `slurm` sets it up for "
                        "countgrid.")],
}
# Nodes documented from a group's file (their keys' comments live there, not in config.yaml).
_FROM_FILES = {"visual": "visual/camera.yaml", "gesture_pad": "gesture_pad/stay.yaml",
               "parallel": "parallel/local.yaml"}
# Nodes a study file fills: documented from the schema (their defaults are the dataclass's).
_STUDY_CLASSES = ((schema.Study, "study."), (schema.Cell, "study.cells.<cell>."),
                  (schema.Stage, "study.stages.<stage>."), (schema.Claim, "study.claims[<i>]."))


def run_comments() -> dict[str, str]:
    """The documentation of a run's keys: conf/config.yaml's comments, the group files' (_FROM_FILES), and
    schema.py's for a condition's fields."""
    conf = Path(CONF_DIR)
    comments = yaml_comments(conf / "config.yaml")
    for node, file in _FROM_FILES.items():
        comments.update(yaml_comments(conf / file, prefix=f"{node}."))
    comments.update({f"condition.{name}": doc for name, doc in _field_comments(schema.Condition).items()})
    return comments


def search_comments(search: str = "lr_hidden") -> dict[str, str]:
    conf = Path(CONF_DIR)
    return {**yaml_comments(conf / "tune.yaml"), **yaml_comments(conf / "search" / f"{search}.yaml", "search.")}


def run_rows(cfg, comments: dict[str, str]) -> tuple[list, list, list]:
    """The rows of a run's keys, its visual input's and its condition's, in the schema's order."""
    camera = OmegaConf.load(Path(CONF_DIR) / "visual" / "camera.yaml")
    rows, visual_rows, condition_rows = [], [], []
    for key, kind, _ in _leaves(schema.Root, ""):
        default = _show(_value(cfg, key))
        if key.startswith("visual.") and key != "visual.source":
            visual_rows.append((key, kind, f"{default} (visual=camera: {_show(_value(camera, key[7:]))})",
                                comments.get(key, "")))
        elif key.startswith(("visual.", "condition.")):
            (visual_rows if key.startswith("visual.") else condition_rows).append(
                (key, kind, default, comments.get(key, "")))
        elif not key.startswith(("study", "tuned")):  # a study and a search's results: docs/conditions.md, search.md
            rows.append((key, kind, default, comments.get(key, "")))
    return rows, visual_rows, condition_rows


def study_rows() -> list[tuple[str, str, str, str]]:
    rows = []
    for cls, prefix in _STUDY_CLASSES:
        field_docs, hints = _field_comments(cls), typing.get_type_hints(cls)
        for field in dataclasses.fields(cls):
            if cls is schema.Study and field.name in ("cells", "stages", "claims"):
                continue
            if field.default is not dataclasses.MISSING:
                default = "(required)" if field.default == "???" else _show(field.default)
            elif field.default_factory is not dataclasses.MISSING:
                default = _show(field.default_factory())
            else:
                default = "(required)"
            kind = "condition" if field.name == "condition" else _type_name(hints[field.name])
            rows.append((prefix + field.name, kind, default, field_docs.get(field.name, "")))
    return rows


def _kind(value) -> str:
    return "any" if value is None else type(value).__name__.replace("dict", "mapping")


def leaf_keys(node, prefix: str = "") -> list[str]:
    """Every leaf key below a config node, in its order."""
    keys = []
    for name in node:
        child = node._get_node(name)
        if isinstance(child, DictConfig) and not child._is_none() and not child._is_missing():
            keys += leaf_keys(child, f"{prefix}{name}.")
        else:
            keys.append(f"{prefix}{name}")
    return keys


def search_rows(tune_cfg, comments: dict[str, str]) -> list[tuple[str, str, str, str]]:
    """Every key of the search's own (tune.*) and of its space (search.*), in the files' order."""
    rows = []
    for key in leaf_keys(tune_cfg.tune, "tune.") + leaf_keys(tune_cfg.search, "search."):
        value = _value(tune_cfg, key)
        kind = "int" if isinstance(value, Raw) and key.endswith("n_jobs") else _kind(value)
        rows.append((key, kind, _show(value), comments.get(key, "")))
    return rows


def fit_comments(space: str = "catalogue") -> dict[str, str]:
    conf = Path(CONF_DIR)
    return {**yaml_comments(conf / "fit.yaml"), **yaml_comments(conf / "fit" / f"{space}.yaml", "fit.")}


def fit_rows(fit_cfg, comments: dict[str, str]) -> list[tuple[str, str, str, str]]:
    """Every key of the fit's own (fit.*), its space's list of dimensions as one row."""
    rows = []
    for key in leaf_keys(fit_cfg.fit, "fit."):
        value = _value(fit_cfg, key)
        shown = f"({len(value)} dimensions: docs/fit.md)" if key == "fit.dimensions" else _show(value)
        rows.append((key, _kind(value), shown, comments.get(key, "")))
    return rows


def group_rows() -> list[str]:
    lines = ["| group | options |", "|---|---|"]
    for group in GROUPS:
        options = _group_files(group) + OTHER_OPTIONS.get(group, [])
        lines.append(f"| `{group}` | " + "; ".join(f"`{name}`: {_cell(first)}" if first else f"`{name}`"
                                                  for name, first in options) + " |")
    return lines


INTRO = [
    "# Configuration reference",
    "",
    "<!-- Generated by `python -m countgrid.reference` from countgrid/config/schema.py and conf/; do not edit."
    " tests/test_docs.py fails when this page is stale. -->",
    "",
    "Every key of a run's config: its type in the schema (`countgrid/config/schema.py`, which refuses unknown keys",
    "and wrong types while Hydra composes), its default as `python -m countgrid` composes it with no",
    "overrides, and the documentation beside it in `conf/`. Override any of them as `key=value`; ranges and",
    "rules between keys are checked before anything trains. Why each model default has its value is on",
    "[the model page](../model.md#defaults-and-where-they-come-from). `python -m countgrid --help` lists",
    "the same keys with their values as a command line composes them.",
]


def sections() -> list[tuple[str, list[str], list[tuple[str, str, str, str]]]]:
    """The page's sections of keys: (heading, the lines under it, the rows of its table)."""
    cfg, tune_cfg, fit_cfg = _composed()
    rows, visual_rows, condition_rows = run_rows(cfg, run_comments())
    return [
        ("Run keys (conf/config.yaml)", [], rows),
        ("The visual input (conf/visual/)", [
            "`visual=ideal` (the default) sets only `visual.source`; the scene and camera keys are unset there",
            "and refused by name. Their defaults under `visual=camera` are in brackets."], visual_rows),
        ("A condition (conf/condition/)", [
            "The selected condition (`condition=c1` by default); a study's cells name their own."], condition_rows),
        ("A study (conf/study/)", [
            "Set by a study file (`+study=1`); `(required)` marks a field a study must give. See",
            "[adding a condition and a study](../conditions.md)."], study_rows()),
        ("The search (python -m countgrid.tune: conf/tune.yaml, conf/search/)", [],
         search_rows(tune_cfg, search_comments())),
        ("The fit (python -m countgrid.fit: conf/fit.yaml, conf/fit/)", [
            "Every key of a run applies to the fit's trials too; these are the fit's own. The space (`fit=catalogue`",
            "by default) sets `fit.name` and `fit.dimensions`: [which reading explains the paper](../fit.md)."],
         fit_rows(fit_cfg, fit_comments())),
    ]


def undocumented() -> list[str]:
    """The keys of the page that have no documentation in conf/ or schema.py (a test fails on any)."""
    return [key for _, _, rows in sections() for key, _, _, doc in rows if not doc.strip()]


def generate() -> str:
    out = list(INTRO)
    for heading, intro, rows in sections():
        out += ["", f"## {heading}", ""] + (intro + [""] if intro else []) + _table(rows)
    out += ["", "## Config groups", ""] + group_rows()
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m countgrid.reference", description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if the page is stale, writing nothing")
    args = parser.parse_args(argv)
    text = generate()
    if args.check:
        if not PAGE.is_file() or PAGE.read_text() != text:
            print(f"{PAGE} is stale: run `python -m countgrid.reference`", file=sys.stderr)
            return 1
        return 0
    PAGE.parent.mkdir(parents=True, exist_ok=True)
    PAGE.write_text(text)
    print(f"wrote {PAGE}")
    return 0
