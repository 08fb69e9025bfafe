"""nox sessions: tests (the default suite), slow (tests marked slow), lint, bench, wheel, docs, cff."""

import glob
import tomllib

import nox

nox.options.sessions = ["tests", "lint"]
nox.options.default_venv_backend = "venv"  # pip: the pinned torch wheel is only visible to pip


# PyTorch's CPU wheel index (README): where pip finds no CPU wheel of the pinned torch without an index.
CPU_INDEX = "https://download.pytorch.org/whl/cpu"


def _torch_pin() -> str:
    with open("constraints.txt") as file:
        return next(line.strip() for line in file if line.startswith("torch=="))


def _install_torch(session):
    """torch's CPU build, as .ci/run and the README install it (not PyPI's default CUDA build)."""
    pin = _torch_pin()
    session.run("sh", "-c", f"python -m pip install --quiet --no-index --no-deps '{pin}' 2>/dev/null || "
                f"python -m pip install --quiet '{pin}' --index-url {CPU_INDEX}", external=True)


def _install(session):
    _install_torch(session)
    session.install("-e", ".[test,cluster]", "-c", "constraints.txt")  # constraints.txt: the torch pinned


@nox.session
def tests(session):
    _install(session)
    session.run("python", "-m", "pytest", *session.posargs)


@nox.session
def slow(session):
    """The slow tests (full-length trainings); not in the default suite."""
    _install(session)
    session.run("python", "-m", "pytest", "-m", "slow", *session.posargs)


@nox.session
def lint(session):
    session.install("ruff>=0.5")
    session.run("ruff", "check", "countgrid", "tests", "noxfile.py", "hydra_plugins")


@nox.session
def bench(session):
    """countgrid's trainer against the plain reference trainer (prints `speedup:` last)."""
    _install(session)
    session.run("python", "-m", "countgrid.bench", *session.posargs)


@nox.session
def wheel(session):
    """The package as a user installs it: build the wheel, install it (not editable) into this fresh venv,
    and run the smoke command, a report, a search and every command's --help from an empty folder."""
    tmp = session.create_tmp()
    session.run("python", "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", f"{tmp}/dist", ".")
    (built,) = glob.glob(f"{tmp}/dist/countgrid-*.whl")
    _install_torch(session)
    session.install(built, "-c", "constraints.txt")
    with session.chdir(tmp):
        session.run("rm", "-rf", "run", "search", "sweeps", external=True)
        session.run("countgrid", "+study=1", "repetitions=2", "test_sets=2", "train.sub_epochs=300",
                    "hydra.run.dir=run", "store=null")
        session.run("countgrid-report", "run")
        session.run("python", "-m", "countgrid.tune", "+study=1", "tune.cells=[c1]", "search.trials=1",
                    "search.repetitions=1", "search.validation_sets=1", "train.sub_epochs=50", "n_jobs=1",
                    "hydra.run.dir=search")
        session.run("python", "-c", "import pandas as pd, pathlib; "
                    "assert len(pd.read_csv('run/results.csv')) == 16; "
                    "assert pathlib.Path('run/countgrid.log').exists(); "
                    "assert pathlib.Path('sweeps/hparams/tuned.yaml').exists(); print('wheel: ok')")
        # every command a user types, from the installed wheel: each script and each `python -m` path
        for script in ("countgrid", "countgrid-report", "countgrid-tune", "countgrid-fit", "countgrid-robot",
                       "countgrid-bench", "countgrid-inspect", "countgrid-store"):
            session.run(script, "--help", silent=True)
        for module in ("countgrid", "countgrid.report", "countgrid.tune", "countgrid.fit", "countgrid.bench",
                       "countgrid.inspect", "countgrid.robot", "countgrid.robot.tables", "countgrid.reference",
                       "countgrid.store"):
            session.run("python", "-m", module, "--help", silent=True)


@nox.session
def docs(session):
    """The documentation site, built as CI builds it: `mkdocs build --strict` (a broken link, a missing
    page or anchor, or an API page that does not render fails). The API pages are read from the source
    (mkdocstrings' static analysis), so only the docs extra is installed."""
    with open("pyproject.toml", "rb") as file:
        session.install(*tomllib.load(file)["project"]["optional-dependencies"]["docs"])
    session.run("mkdocs", "build", "--strict", "--site-dir", f"{session.create_tmp()}/site", *session.posargs,
                env={"NO_MKDOCS_2_WARNING": "1"})


@nox.session
def cff(session):
    """CITATION.cff against the Citation File Format's schema (cffconvert pins an old jsonschema, so it
    has a venv of its own)."""
    session.install("cffconvert>=2")
    session.run("cffconvert", "--validate", "--infile", "CITATION.cff")
