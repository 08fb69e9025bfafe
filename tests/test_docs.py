"""The documentation against the code: the configuration reference is the schema's and conf/'s as they are
now, every command block marked runnable in README.md and docs/ runs, and nothing in the repository points
to a page or file it does not hold."""

from __future__ import annotations

import dataclasses
import os
import re
import shlex
from pathlib import Path

import pytest
from conftest import in_process

from countgrid.command import reference
from countgrid.config import schema

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = [ROOT / "README.md", *sorted(DOCS.rglob("*.md"))]

# A fenced block preceded by `<!-- runnable -->` runs each countgrid command in smoke mode (debug=smoke,
# nothing stored); `<!-- runnable: config -->` composes each command's config only (`--cfg job`: a full run
# would be too long), which still refuses a renamed key or group; `<!-- runnable: file PATH -->` before a
# YAML block writes it to PATH in the folder the page's commands run in.
_MARK = re.compile(r"<!-- runnable(?::\s*(?P<mode>config|file (?P<path>\S+)))? -->\s*\n```[\w-]*\n(?P<body>.*?)\n```",
                   re.S)


def _blocks(page: Path) -> list[tuple[str, str | None, str]]:
    return [(m["mode"] or "smoke", m["path"], m["body"]) for m in _MARK.finditer(page.read_text())]


def _commands(body: str) -> list[str]:
    lines = body.replace("\\\n", " ").splitlines()
    return [line.split(" #")[0].strip() for line in lines if line.strip() and not line.lstrip().startswith("#")]


def _jobs(args: list[str]) -> list[list[str]]:
    """A multirun's overrides as single runs, as `--cfg job` needs: each value of each sweep once, the
    other sweeps at their first value."""
    args = [arg for arg in args if arg not in ("-m", "--multirun")]
    sweeps = [i for i, arg in enumerate(args) if "=" in arg and "," in arg.split("=", 1)[1]
              and not arg.split("=", 1)[1].startswith(("[", "{", "'", '"'))]
    firsts = list(args)
    for i in sweeps:
        firsts[i] = args[i].split(",")[0]
    jobs = [firsts]
    for i in sweeps:
        key, values = args[i].split("=", 1)
        jobs += [firsts[:i] + [f"{key}={value}"] + firsts[i + 1:] for value in values.split(",")[1:]]
    return jobs


def _argvs(command: str, mode: str, cwd: Path) -> list[list[str]]:
    words = [os.path.expandvars(word.replace("$PWD", str(cwd))) for word in shlex.split(command)]
    assert words[:2] == ["python", "-m"] and words[2].split(".")[0] == "countgrid", \
        f"a runnable block may hold only `python -m countgrid...` commands: {command!r}"
    module, args = words[2], words[3:]
    if mode == "config":
        assert module in _ROOTS, f"`runnable: config` composes countgrid's and countgrid.tune's configs: {command!r}"
        return [[module, *job] for job in _jobs(args)]
    if module in ("countgrid", "countgrid.tune"):
        keys = {arg.split("=")[0].lstrip("+") for arg in args}
        multirun = "-m" in args or "--multirun" in args
        args += [a for a in ("debug=smoke", "store=null") if a.split("=")[0] not in keys]
        place = "hydra.sweep.dir" if multirun else "hydra.run.dir"
        if place not in keys:
            args.append(f"{place}=outputs/docs")
    return [[module, *args]]


_ROOTS = {"countgrid": "config", "countgrid.tune": "tune", "countgrid.fit": "fit"}


def _compose(module: str, args: list[str]) -> None:
    """What `--cfg job` checks, in this process (a process per command would cost seconds each): Hydra
    composes the config against the schema, then config.validate checks values and rules between keys."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from countgrid.command.cli import quote_study_overrides
    from countgrid.config import CONF_DIR, validate

    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose(config_name=_ROOTS[module], overrides=quote_study_overrides(args))
    OmegaConf.resolve(cfg)
    validate(cfg)


FIRST_PAGES = ("README.md", "docs/getting-started.md")


def _runnable() -> list:
    params = []
    for page in PAGES:
        blocks = _blocks(page)
        if any(mode == "smoke" or mode == "config" for mode, _, _ in blocks):
            # the pages a newcomer runs first in the default suite, every other page with the slow tests
            marks = () if page.relative_to(ROOT).as_posix() in FIRST_PAGES else (pytest.mark.slow, pytest.mark.slow_ci)
            params.append(pytest.param(page, blocks, id=str(page.relative_to(ROOT)), marks=marks))
    return params


def test_some_blocks_are_marked_runnable():
    assert len([p for p in _runnable()]) >= 3


_DONE: set[tuple] = set()  # what earlier pages ran: the same steps from the same start need not run twice


@pytest.mark.parametrize("page, blocks", _runnable())
def test_runnable_blocks_run(page, blocks, tmp_path):
    """Each page's runnable blocks, in order, in one fresh folder (a file block is there for the commands
    after it), each command in this process as `python -m` runs it. A command that another page ran after the
    same files and commands is not run again (README.md and getting-started.md share their smoke run)."""
    env = {"HYDRA_FULL_ERROR": "0", "PWD": str(tmp_path)}
    history: tuple = ()
    skipped: list[tuple[str, str]] = []  # run only if a later command of this page needs what they made
    for mode, path, body in blocks:
        if mode.startswith("file"):
            (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
            (tmp_path / path).write_text(body + "\n")
            history += (path, body)
            continue
        for command in _commands(body):
            history += (mode, command)
            if history in _DONE:
                skipped.append((mode, command))
                continue
            _DONE.add(history)
            if mode == "config":  # composes from the page's files only, not from what commands made
                _run(page, command, mode, tmp_path, env)
                continue
            for earlier_mode, earlier in skipped + [(mode, command)]:
                _run(page, earlier, earlier_mode, tmp_path, env)
            skipped = []


def _run(page: Path, command: str, mode: str, cwd: Path, env: dict) -> None:
    for argv in _argvs(command, mode, cwd):
        if mode == "config":
            _compose(argv[0], argv[1:])
            continue
        # in this process (conftest.in_process): the command's own code path, without a process's start
        with pytest.MonkeyPatch.context() as monkeypatch:
            for key, value in env.items():
                monkeypatch.setenv(key, value)
            try:
                in_process(monkeypatch, cwd)(*argv[1:], module=argv[0])
            except SystemExit as stop:
                assert stop.code in (0, None), f"{page.name}: {command}\n{' '.join(argv)}: exit {stop.code}"


def test_config_reference_is_current():
    assert reference.PAGE.read_text() == reference.generate(), \
        "docs/reference/config.md is stale: run `python -m countgrid.reference`"


def test_config_reference_sees_a_new_schema_key(monkeypatch):
    """A key added to the schema changes the generated page, so the comparison above fails until the
    page is regenerated."""
    extended = dataclasses.make_dataclass("Model", [("brand_new", int, dataclasses.field(default=3))],
                                          bases=(schema.Model,))
    monkeypatch.setattr(schema, "Model", extended)
    text = reference.generate()
    assert "`model.brand_new`" in text
    assert text != reference.PAGE.read_text()


def test_every_schema_key_is_on_the_reference_page():
    page = reference.PAGE.read_text()
    for key, _, _ in reference._leaves(schema.Root, ""):
        if not key.startswith(("study", "tuned")):
            assert f"`{key}`" in page, key


def _rows(page: str) -> list[list[str]]:
    return [[cell.strip() for cell in re.split(r"(?<!\\)\|", line)[1:-1]]
            for line in page.splitlines() if line.startswith("| `")]


def test_every_key_of_the_reference_has_its_documentation_and_default():
    """Each key once, with a default and the comment beside it in conf/ (or schema.py); the search's keys
    and every config group (hparams and the launchers too) with each option's text."""
    assert reference.undocumented() == [], "keys without a comment in conf/ or schema.py"
    page = reference.PAGE.read_text()
    keys = [row[0] for row in _rows(page) if len(row) == 4]
    assert len(keys) == len(set(keys)), "a key has more than one row"
    for row in _rows(page):
        if len(row) == 4:
            assert row[2] and row[2] != "-" and row[3] and row[3] != reference.UNDOCUMENTED, row
    for key in ("search.sampler.name", "search.pruner.n_warmup_steps", "train.adam_betas", "train.adam_eps",
                "visual.scene.jitter_steps", "tune.n_jobs"):
        assert f"| `{key}` |" in page, key
    groups = {row[0].strip("`"): row[1] for row in _rows(page) if len(row) == 2}
    assert set(groups) == set(reference.GROUPS)
    for group in ("hparams", "hydra/launcher"):
        for option in ("tuned", "tuned_shared") if group == "hparams" else ("slurm", "joblib", "submitit_local"):
            assert re.search(rf"`{option}`: \w", groups[group]), (group, option)


def test_a_row_of_the_reference_is_one_keys_text():
    """A comment spanning keys (one key's sentence continued beside the next) or a file's header glued onto a
    key would leave a row with unbalanced brackets, one ending mid-sentence, or a file's opening words."""
    headers = [reference._opening(path) for path in sorted(Path(reference.CONF_DIR).rglob("*.yaml"))]
    for _, _, rows in reference.sections():
        for key, _, _, doc in rows:
            opened, closed = (sum(doc.count(c) for c in chars) for chars in ("([{", ")]}"))
            assert opened == closed, f"{key}: {doc!r} spans keys"  # [0, 1) counts as balanced
            assert not re.search(r"[,(:]$|\b(and|or|the|of)$", doc.strip()), f"{key}: {doc!r} ends mid-sentence"
            assert not any(h and h in doc for h in headers), f"{key}: a file's header is glued onto {doc!r}"


def test_the_reference_fails_on_a_key_without_a_comment(monkeypatch):
    """A new key with no comment is named by reference.undocumented (the test above fails), not dropped."""
    extended = dataclasses.make_dataclass("Model", [("brand_new", int, dataclasses.field(default=3))],
                                          bases=(schema.Model,))
    monkeypatch.setattr(schema, "Model", extended)
    assert reference.undocumented() == ["model.brand_new"]
    assert "| `model.brand_new` | int | (unset) | **undocumented** |" in reference.generate()


def test_the_reference_splits_a_comment_at_its_key(tmp_path):
    """yaml_comments: a multi-line comment is one key's; the file's header is no key's; a block comment above
    a key is its own."""
    path = tmp_path / "probe.yaml"
    path.write_text("# The file: what it is.\nfirst: 1   # one sentence\n                 # continued\n"
                    "second: 2\n\n# above the third\nthird: 3\n")
    assert reference.yaml_comments(path) == {"first": "one sentence continued", "third": "above the third"}


def _slug(heading: str) -> str:
    """Python-Markdown's toc slug, as MkDocs makes a heading's anchor."""
    text = re.sub(r"[^\w\s-]", "", re.sub(r"`|\*", "", heading)).strip().lower()
    return re.sub(r"[-\s]+", "-", text)


def _anchors(page: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    return {_slug(m[1]) for m in re.finditer(r"^#+\s+(.*)$", text, re.M)}


_SOURCES = [p for part in ("countgrid", "conf", "tests", "sweeps", "hydra_plugins")
            for p in sorted((ROOT / part).rglob("*")) if p.suffix in (".py", ".yaml", ".cpp", ".md")]
_SOURCES += [ROOT / name for name in ("README.md", "CHANGELOG.md", "noxfile.py", "pyproject.toml", "mkdocs.yml")]


def test_references_point_inside_the_repository():
    """No SPEC.md or other outside file is cited, and every `docs/<page>.md#<anchor>` named in the code,
    configs, tests and README exists with that heading."""
    this = Path(__file__).resolve()
    for path in _SOURCES:
        if not path.is_file() or path.resolve() == this:
            continue
        text = path.read_text(errors="replace")
        assert not re.search(r"\bSPEC\b|SPEC\.md|\.\./shared/|icub_kinematics\.md", text), \
            f"{path.relative_to(ROOT)} cites a document that is not in the repository"
        for page, anchor in re.findall(r"docs/([\w/.-]+\.md)(?:#([\w-]+))?", text):
            target = DOCS / page
            assert target.is_file(), f"{path.relative_to(ROOT)} names docs/{page}, which does not exist"
            if anchor:
                assert anchor in _anchors(target), f"{path.relative_to(ROOT)}: docs/{page}#{anchor} has no heading"
