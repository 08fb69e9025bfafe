"""What a run's results say: what the run folders state (analysis), the paper's tests (statistics), the
distance to the published values (agreement, sensitivity), the figures and forest plot, report.md
(build, its parts in markdown), the docs' results page (docs_page) and the kept networks step by step
(networks).
`python -m countgrid.report RUN_DIR...`."""


# The names of the module countgrid.report before 0.5.0, read from here for one release (countgrid._moved).
_OLD_NAMES = frozenset({
    "COUNTS", "COUNT_PREFIXES", "DETAILS", "FIRST", "PRETRAIN_ORDER", "RENAMED", "TABLES", "camera_line",
    "cell_names", "claims_heading", "claims_markdown", "column_name", "draw", "errors_markdown",
    "fidelity_markdown", "headline", "main", "omnibus_lines", "pretraining_tables", "provenance_lines",
    "reading_line", "results_frame", "table_markdown", "tidy", "words_markdown", "write_report", "write_run",
    "write_tables"})


def _write_run_and_report(out_dir, results, info: dict, networks: bool = False) -> None:
    """countgrid.report.write_run as it was: the run folder written, then its report built."""
    from countgrid.report.build import build
    from countgrid.runs.folder import write_run

    write_run(out_dir, results, info, networks=networks)
    build([out_dir], out_dir)


def __getattr__(name: str):
    from countgrid._moved import forward

    if name == "write_run":
        import warnings

        warnings.warn("countgrid.report.write_run moved to countgrid.runs.folder.write_run in countgrid 0.5.0, which "
                      "no longer builds the report (countgrid.report.build.build does); the old path, which does "
                      "both, goes in 0.6.0", DeprecationWarning, stacklevel=2)
        globals()["write_run"] = _write_run_and_report  # warned once: a from-import asks twice
        return _write_run_and_report
    return forward(__name__, ("countgrid.report.markdown", "countgrid.runs.folder", "countgrid.report.build",
                              "countgrid.report.__main__"), name, _OLD_NAMES)
