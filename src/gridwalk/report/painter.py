"""The report of `gridwalk run`, drawn by a helper process that imports matplotlib while the run learns.

Importing matplotlib costs about 0.4 s, as much as the whole paper-map run; a helper started before learning
pays it on the machine's other core, then draws the moment the run folder is in place (a process that has
matplotlib loaded already draws itself). The helper is this
module run as `python -m gridwalk.report.painter`: it reads one line (the run folder) on stdin, draws with
gridwalk.report.write, and answers one JSON line. If it cannot start or dies without an answer, the report is
drawn in this process instead, so a broken helper costs time, never the report; errors of the drawing itself
(a bad run folder) are the same either way.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from gridwalk.errors import UserError


class Painter:
    def __init__(self, proc: subprocess.Popen | None):
        self.proc = proc

    @classmethod
    def start(cls) -> "Painter":
        if "matplotlib" in sys.modules:  # already paid for in this process (a notebook, a test session)
            return cls(None)
        try:
            proc = subprocess.Popen([sys.executable, "-m", "gridwalk.report.painter"], stdin=subprocess.PIPE,
                                    stdout=subprocess.PIPE, stderr=None if os.environ.get("GRIDWALK_DEBUG")
                                    else subprocess.DEVNULL, text=True, env={**os.environ, "MPLBACKEND": "Agg"})
        except OSError:
            proc = None
        return cls(proc)

    def draw(self, run_dir: str | Path):
        from gridwalk.report.build import Written, write

        answer = None
        if self.proc is not None:
            try:
                out, _ = self.proc.communicate(str(Path(run_dir).resolve()) + "\n", timeout=600)
                answer = json.loads(out.strip().splitlines()[-1]) if out.strip() else None
            except (OSError, ValueError, subprocess.TimeoutExpired):
                answer = None
            finally:
                self.close()
        if not isinstance(answer, dict) or not ("folder" in answer or "user_error" in answer):
            return write(run_dir)  # no helper, or it died: draw here
        if "user_error" in answer:
            raise UserError(answer["user_error"])
        return Written(Path(answer["folder"]), tuple(answer["pictures"]), float(answer["seconds"]))

    def close(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def _warm() -> None:
    """Import matplotlib and load the font: what the first figure of a process would wait for."""
    from gridwalk.report import figures

    Figure = figures._mpl()
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = Figure(figsize=(1, 1))
    fig.text(0.5, 0.5, "gridwalk ×°")
    FigureCanvasAgg(fig).draw()


def main() -> int:
    _warm()
    line = sys.stdin.readline().rstrip("\n")
    if not line:
        return 0  # the run failed or was interrupted: nothing to draw
    from gridwalk.report.build import write

    try:
        done = write(line, fork=True)  # this process is single-threaded and warm: both cores draw
        answer = {"folder": str(done.folder), "pictures": list(done.pictures), "seconds": done.seconds}
    except UserError as e:
        answer = {"user_error": str(e)}
    print(json.dumps(answer), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
