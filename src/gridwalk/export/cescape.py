"""Text from input (a profile's name, map rows, notes) written into generated C goes through `c_escape`.

The one rule (docs/outputs.md): in a string literal every byte outside printable ASCII, and `"`, `\\` and `?`
(trigraphs), is a 3-digit octal escape or a two-character escape, so the literal holds exactly the input's UTF-8
bytes and cannot end early or splice lines; in a comment only printable ASCII is kept (anything else becomes
`?`), and `*/` and `/*` are broken apart, so the comment cannot end early or nest. Either way the result is
one line: a newline cannot start a preprocessor directive.
"""

from __future__ import annotations

_SIMPLE = {ord("\\"): "\\\\", ord('"'): '\\"', ord("?"): "\\?", ord("\n"): "\\n", ord("\t"): "\\t",
           ord("\r"): "\\r"}


def _literal(text: str) -> str:
    out = []
    for b in text.encode("utf-8", "surrogateescape"):
        if b in _SIMPLE:
            out.append(_SIMPLE[b])
        elif 0x20 <= b < 0x7F:
            out.append(chr(b))
        else:
            out.append(f"\\{b:03o}")  # octal escapes stop after 3 digits; hex ones would swallow what follows
    return '"' + "".join(out) + '"'


def _comment(text: str) -> str:
    s = "".join(c if " " <= c <= "~" else "?" for c in text)
    while "*/" in s or "/*" in s:
        s = s.replace("*/", "* /").replace("/*", "/ *")
    # and it cannot join the comment's own `/*` or `*/` around it
    return (" " if s[:1] in ("/", "*") else "") + s + (" " if s[-1:] in ("/", "*") else "")


def c_escape(text: str, context: str) -> str:
    """`text` made safe for C: context "string" gives a complete literal with its quotes, "comment" gives
    text to place inside a `/* ... */` comment."""
    if not isinstance(text, str):
        raise TypeError(f"c_escape wants a str, got {type(text).__name__}")
    if context == "string":
        return _literal(text)
    if context == "comment":
        return _comment(text)
    raise ValueError(f"c_escape: context must be 'string' or 'comment', got {context!r}")
