"""The command line every Hydra command of countgrid shares: how a command starts and ends (cli), the
preflight's one line for a malformed file, an unknown group or a bad value, exit 2 (problems), the groups a
command has (groups), the --help text made from the schema and the configs' comments (helptext), and the
config reference page (reference)."""
