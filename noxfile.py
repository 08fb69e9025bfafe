"""nox sessions: tests (the default suite), slow (tests marked slow), lint, bench."""

import nox

nox.options.sessions = ["tests", "lint"]
nox.options.default_venv_backend = "venv"  # pip: the pinned torch wheel is only visible to pip


def _install(session):
    session.install("-e", ".[test]", "-c", "constraints.txt")  # constraints.txt: the torch of these machines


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
    session.run("ruff", "check", "countgrid", "tests", "noxfile.py")


@nox.session
def bench(session):
    """countgrid's trainer against the plain reference trainer (prints `speedup:` last)."""
    _install(session)
    session.run("python", "-m", "countgrid.bench", *session.posargs)
