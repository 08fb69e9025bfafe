"""`python -m countgrid.reference`: the command's name only; the page is countgrid.command.reference's."""

from countgrid.command.reference import main

if __name__ == "__main__":
    main()
