"""Pictures of a run and one self-contained page that shows it all: `RUN_DIR/report/`.

    from gridwalk import report
    report.write("runs/paper")            # -> runs/paper/report/ (PNG figures + report.html)
    fig = report.figure("runs/paper", "grid")   # one picture: fig.png() is the PNG; a notebook shows it

The figures are drawn from the run folder's files, so `gridwalk report RUN_DIR` redraws them after
`gridwalk firmware build|sim` or `gridwalk twin` added their outputs. They are drawn with Pillow
(gridwalk.report.canvas), imported only when something is drawn; not with matplotlib, whose import alone
takes as long as a whole run on the paper map.
"""

from gridwalk.report.build import FIGURES, available, figure, write

__all__ = ["FIGURES", "available", "figure", "write"]
