"""`python -m countgrid.report RUN_DIR...` (and `countgrid-report`): report.md and its figures for runs, or
with --docs a page of the docs site."""

from __future__ import annotations

from argparse import RawDescriptionHelpFormatter
from pathlib import Path

from countgrid.errors import InputError, Parser, guarded
from countgrid.files import folder_problem
from countgrid.report import build as build_module
from countgrid.report import docs_page as docspage
from countgrid.report.build import build


@guarded
def main(argv=None) -> None:
    parser = Parser(prog="countgrid-report", description=build_module.__doc__,
                    formatter_class=RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="run directories or multirun directories")
    parser.add_argument("--out", type=Path, default=None, help="where to write (default: the first run directory)")
    parser.add_argument("--docs", type=Path, default=None, metavar="PAGE",
                        help="write the report as a page of the docs site instead (e.g. docs/report-example.md, "
                             "its figures as small PNGs beside it); the run folders are only read")
    args = parser.parse_args(argv)
    for path in args.runs:
        if not path.is_dir():
            raise InputError(f"{path}: no such folder; give a run directory (python -m countgrid writes "
                             "outputs/<date>/<time>/) or a multirun directory")
    if args.docs is not None:
        command = f"python -m countgrid.report {' '.join(map(str, args.runs))} --docs {args.docs}"
        for written in docspage.write(args.runs, args.docs, command):
            print(f"wrote {written}")
        return
    out = args.out or args.runs[0]
    if (why := folder_problem(out)) is not None:
        raise InputError(f"{'--out ' if args.out else ''}{out} cannot be written ({why}); choose another folder")
    for written in build(args.runs, out):
        print(f"wrote {written}")


if __name__ == "__main__":
    main()
