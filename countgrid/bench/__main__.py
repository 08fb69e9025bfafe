"""`python -m countgrid.bench` (and `countgrid-bench`)."""

from countgrid.bench.speed import main

if __name__ == "__main__":
    main()
