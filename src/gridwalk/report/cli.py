"""`gridwalk report RUN_DIR`: (re)draw a run folder's figures and report.html into RUN_DIR/report/."""

from __future__ import annotations


def _cmd_report(args) -> int:
    import math

    from gridwalk.errors import UserError
    from gridwalk.report import write

    if args.cell_cm is not None and not (math.isfinite(args.cell_cm) and args.cell_cm > 0):
        raise UserError(f"--cell-cm: {args.cell_cm!r} is not a positive number")
    done = write(args.run_dir, trials=args.trials, cell_cm=args.cell_cm, force=args.force)
    if not args.quiet:
        print(f"wrote {done.html} ({len(done.pictures)} figures: {', '.join(done.pictures)}) "
              f"in {done.seconds:.2f} s")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("report", help="draw RUN_DIR/report/: figures (PNG) and one self-contained report.html")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder written by `gridwalk run`")
    p.add_argument("--trials", metavar="FILE.csv", default=None,
                   help="real trials (multiplier,trial,reached[,error_cm]) to draw as the paper's Fig. 6; kept in "
                        "RUN_DIR/report/trials.csv for later redraws")
    p.add_argument("--cell-cm", type=float, default=None, help="cell size of those trials (default: the run's)")
    p.add_argument("--force", action="store_true",
                   help="replace RUN_DIR/report even if it holds files gridwalk did not write")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=_cmd_report)
