"""`python -m countgrid.store ls|verify|prune STORE`: countgrid.store.command."""

from countgrid.store.command import main

if __name__ == "__main__":
    main()
