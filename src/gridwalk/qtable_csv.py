"""q_table.csv, fast at every size: `state,row,col,Left,Down,Right,Up`, each value in Python's shortest exact
form (`repr`), so the file reads back bit for bit and is the very text the csv module would write.

A 1024 x 1024 map has 4 M values; formatting each with `repr` takes seconds, but a learned table holds few
distinct values (powers of gamma, mostly), so each distinct bit pattern is formatted once and a compiled loop
lays the rows out. The loop is written once; maps up to SMALL states run it in CPython (no compile)."""

from __future__ import annotations

import numpy as np

from gridwalk._jit import compiled
from gridwalk.grid import ACTIONS

SMALL = 4096
HEADER = ",".join(("state", "row", "col", *ACTIONS)) + "\n"


def _put_int(out, p, v):
    """Decimal digits of v >= 0 at out[p:], returns the end."""
    n, t = 1, v // 10
    while t > 0:
        t //= 10
        n += 1
    for i in range(n - 1, -1, -1):
        out[p + i] = 48 + v % 10
        v //= 10
    return p + n


def _rows(n_cols, idx, text, start, out):
    """One line per state into out: the state, its row and column, then the texts of idx[s] (text[start[k]:
    start[k + 1]] is distinct value k). Returns the number of bytes written."""
    p = 0
    for s in range(idx.shape[0]):
        p = _put_int(out, p, s)
        out[p] = 44
        p = _put_int(out, p + 1, s // n_cols)
        out[p] = 44
        p = _put_int(out, p + 1, s % n_cols)
        for a in range(idx.shape[1]):
            out[p] = 44
            p += 1
            k = idx[s, a]
            for b in range(start[k], start[k + 1]):
                out[p] = text[b]
                p += 1
        out[p] = 10
        p += 1
    return p


def render(q: np.ndarray, n_cols: int) -> bytes:
    """The whole q_table.csv of Q (S, A) on a map n_cols wide."""
    q = np.ascontiguousarray(q, dtype=np.float64)
    bits, idx = np.unique(q.view(np.int64), return_inverse=True)  # bit patterns: -0.0 stays -0.0
    texts = [repr(v).encode("ascii") for v in bits.view(np.float64).tolist()]
    start = np.zeros(len(texts) + 1, dtype=np.int64)
    np.cumsum([len(t) for t in texts], out=start[1:])
    text = np.frombuffer(b"".join(texts), dtype=np.uint8)
    n = q.shape[0]
    width = 3 * (len(str(n)) + 1) + q.shape[1] * (int(np.diff(start).max()) + 1)
    out = np.empty(n * width, dtype=np.uint8)
    rows = compiled(_rows, (_put_int,)) if n > SMALL else _rows
    end = rows(np.int64(n_cols), idx.reshape(q.shape).astype(np.int64), text, start, out)
    return HEADER.encode("ascii") + out[:end].tobytes()
