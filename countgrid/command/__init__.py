"""The command line every Hydra command of countgrid shares: the preflight that turns a malformed file, an
unknown group or a bad value into one line and exit 2 (cli), the --help text made from the schema and the
configs' comments (helptext), and the config reference page (reference)."""
