"""The install's words against the pins, and the citation against the release it names."""

import re
import tomllib
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
CPU_INDEX = "https://download.pytorch.org/whl/cpu"  # PyTorch's CPU wheel index, as its install page names it
HOME = "https://github.com/countgrid/countgrid"


def pinned_torch() -> str:
    pins = [line for line in (ROOT / "constraints.txt").read_text().splitlines() if line.startswith("torch")]
    assert len(pins) == 1 and pins[0].startswith("torch=="), pins
    return pins[0].split("==", 1)[1]


def install_block(page: Path) -> list[str]:
    """The commands of a page's first bash block that makes a venv: its install lines."""
    for block in re.findall(r"```bash\n(.*?)```", page.read_text(), re.S):
        if "python3 -m venv" in block:
            return [line.split("#")[0].strip() for line in block.splitlines()]
    raise AssertionError(f"{page.name} has no install block")


def test_the_install_takes_torchs_cpu_build_of_the_pinned_version():
    """README and getting started: torch's CPU build from PyTorch's CPU index at the version
    constraints.txt pins, then the package under the pins; a drift of either fails here."""
    version = pinned_torch()
    for page in (ROOT / "README.md", ROOT / "docs" / "getting-started.md"):
        lines = install_block(page)
        torch = [line for line in lines if line.startswith("pip install torch")]
        assert torch == [f"pip install torch=={version} --index-url {CPU_INDEX}"], f"{page.name}: {torch}"
        package = [line for line in lines if line.startswith("pip install -e")]
        assert package == ['pip install -e ".[test,cluster]" -c constraints.txt'], f"{page.name}: {package}"
        assert lines.index(torch[0]) < lines.index(package[0]), f"{page.name}: torch's CPU build comes first"
        text = page.read_text()
        assert "(CPU)" not in text.split("```bash", 2)[1], f"{page.name}: the pin names a version, not a build"
        words = " ".join(text.split())
        assert "CUDA" in words and "GPU build works" in words and "several GB" in words, page.name


def test_ci_and_nox_install_torch_as_the_readme_does():
    """.ci/run and noxfile.py read the pin from constraints.txt and fall back to PyTorch's CPU index: a fresh
    clone off these machines gets the CPU build, not PyPI's CUDA one."""
    ci = (ROOT / ".ci" / "run").read_text()
    assert "grep -E '^torch==' constraints.txt" in ci and f"--index-url {CPU_INDEX}" in ci
    assert ci.index(CPU_INDEX) < ci.index('pip install --quiet -e ".[test,cluster]" -c constraints.txt')
    nox = (ROOT / "noxfile.py").read_text()
    assert f'CPU_INDEX = "{CPU_INDEX}"' in nox and 'line.startswith("torch==")' in nox
    assert "torch==" + pinned_torch() in (ROOT / "constraints.txt").read_text() and CPU_INDEX in \
        (ROOT / "constraints.txt").read_text()


def project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def test_the_citation_names_the_release_the_results_are_of():
    """CITATION.cff, the BibTeX entry and the CHANGELOG's newest release name pyproject's version; the newest
    release is dated as the citation is; nothing is above it but an empty Unreleased section."""
    version = project()["version"]
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["version"] == version
    changelog = (ROOT / "CHANGELOG.md").read_text()
    sections = re.findall(r"^## \[([^\]]+)\](?: - (\d{4}-\d{2}-\d{2}))?$", changelog, re.M)
    releases = [(name, date) for name, date in sections if name != "Unreleased"]
    assert releases[0] == (version, str(cff["date-released"])), releases[:2]
    unreleased = re.search(r"^## \[Unreleased\]\n(.*?)^## \[", changelog, re.M | re.S)
    assert unreleased is None or not unreleased.group(1).strip(), "the Unreleased section above the release is empty"
    bibtex = re.search(r"@software\{countgrid,(.*?)\n\}", (ROOT / "docs" / "citing.md").read_text(), re.S).group(1)
    assert re.search(r"version\s*=\s*\{" + re.escape(version) + r"\}", bibtex), bibtex
    assert re.search(r"url\s*=\s*\{" + re.escape(HOME) + r"\}", bibtex), bibtex


def test_the_citation_and_the_package_say_where_the_code_lives():
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["repository-code"] == HOME
    assert project()["urls"]["Repository"] == HOME
    assert "git_commit" in cff["message"] and "run.json" in cff["message"]


def test_a_run_records_the_checkouts_version_and_commit():
    """provenance.source: in a source checkout the version is pyproject's (an editable install's metadata keeps
    the version it was installed at) and the commit is HEAD's."""
    from countgrid.runs import provenance
    source = provenance.source()
    assert source["version"] == provenance.versions()["countgrid"] == project()["version"]
    if source["git_commit"] is not None:
        assert re.fullmatch(r"[0-9a-f]{40}", source["git_commit"])


def _entry(module: str) -> Path:
    path = ROOT / Path(*module.split("."))
    # a module beside a folder of its name (countgrid/robot/tables.py and its tables/) is the module
    return path.with_suffix(".py") if path.with_suffix(".py").is_file() else path / "__main__.py"


def test_the_docs_call_hydra_apps_only_the_commands_that_are():
    """getting started names the Hydra apps (a task under countgrid.command.cli.command, taking key=value) and the
    commands that are not (argparse options): each as it is, and every Hydra app of the package named."""
    text = " ".join((ROOT / "docs" / "getting-started.md").read_text().split())
    hydra_apps = re.findall(r"python -m ([\w.]+)", re.search(r"\(([^()]*)\) are Hydra apps", text).group(1))
    others = re.findall(r"python -m ([\w.]+)", re.search(r"((?:`python -m [\w.]+`,? (?:and )?)+)are not Hydra apps",
                                                         text).group(1))
    assert hydra_apps and others
    for module in hydra_apps:
        assert "@command(" in _entry(module).read_text(), f"{module} is called a Hydra app"
    for module in others:
        assert "@command(" not in _entry(module).read_text(), f"{module} is called not a Hydra app"
    every = {str(p.relative_to(ROOT).with_suffix("")).replace("/", ".").removesuffix(".__main__")
             for p in (ROOT / "countgrid").rglob("*.py") if "@command(" in p.read_text() and p.name != "cli.py"}
    assert every == set(hydra_apps), f"Hydra apps the docs do not name: {every - set(hydra_apps)}"
