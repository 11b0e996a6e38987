"""`gridwalk report RUN_DIR`: (re)draw a run folder's figures and report.html into RUN_DIR/report/."""

from __future__ import annotations


def _cmd_report(args) -> int:
    from gridwalk.report import write

    done = write(args.run_dir)
    if not args.quiet:
        print(f"wrote {done.html} ({len(done.pictures)} figures: {', '.join(done.pictures)}) "
              f"in {done.seconds:.2f} s")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("report", help="draw RUN_DIR/report/: figures (PNG) and one self-contained report.html")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder written by `gridwalk run`")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=_cmd_report)
