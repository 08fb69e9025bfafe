"""What a run's results say: the run folder read back (analysis), the paper's tests (statistics), the
distance to the published values (agreement, sensitivity), the figures and forest plot, report.md
(build), the docs' results page (docs_page) and the kept networks step by step (networks).
`python -m countgrid.report RUN_DIR...`."""
