"""What a run's results say: what the run folders state (analysis), the paper's tests (statistics), the
distance to the published values (agreement, sensitivity), the figures and forest plot, report.md
(build, its parts in markdown), the docs' results page (docs_page) and the kept networks step by step
(networks).
`python -m countgrid.report RUN_DIR...`."""

