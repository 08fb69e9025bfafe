"""`python -m countgrid.inspect` (and `countgrid-inspect`): the command's name only; what it does is
countgrid.report.networks'. Kept as a module of its own because users type it (a package folder of
that name would shadow the standard library's inspect just the same)."""

from countgrid.report.networks import main

if __name__ == "__main__":
    main()
