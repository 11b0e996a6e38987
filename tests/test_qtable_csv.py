"""q_table.csv: the fast writer gives the csv module's exact text, in CPython and compiled, and reads back."""

import csv
import io

import numpy as np
import pytest

from gridwalk import qtable_csv
from gridwalk.grid import ACTIONS


def with_csv_module(q, n_cols):
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["state", "row", "col", *ACTIONS])
    w.writerows([s, s // n_cols, s % n_cols, *v] for s, v in enumerate(q.tolist()))
    return buf.getvalue().encode()


@pytest.mark.parametrize("n_states,n_cols", [(1, 1), (16, 4), (30, 1), (4096, 64), (5000, 50)])
def test_same_text_as_the_csv_module(n_states, n_cols):
    rng = np.random.default_rng(n_states)
    q = rng.random((n_states, 4)) * rng.choice([1e-300, 1e-9, 1.0, 1e12], size=(n_states, 4))
    q[0, :2] = (0.0, -0.0)
    q[-1] = 0.99 ** 700
    text = qtable_csv.render(q, n_cols)
    assert text == with_csv_module(q, n_cols)
    back = np.array([[float(x) for x in row[3:]] for row in list(csv.reader(io.StringIO(text.decode())))[1:]])
    assert back.tobytes() == q.tobytes()


def test_compiled_and_cpython_loops_agree(monkeypatch):
    q = np.random.default_rng(1).random((300, 4))
    want = qtable_csv.render(q, 20)
    monkeypatch.setattr(qtable_csv, "SMALL", 10)  # forces the compiled loop
    assert qtable_csv.render(q, 20) == want
