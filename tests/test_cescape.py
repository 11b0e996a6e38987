"""gridwalk.export.cescape.c_escape: text from input cannot leave its C string literal or comment. Checked by
the C compiler itself: the escaped text compiles, and the program prints back exactly the input's bytes."""

import shutil
import subprocess

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gridwalk.export.cescape import c_escape

HOSTILE = [
    "x */ static const int injected = 42; /*",
    'a\n#include "/etc/passwd"\nb',
    '"; int injected = 1; const char *s = "',
    "back\\slash\\", "tri??/graph??=", "*/", "/*", "*", "/", "", "ünïcødé ✓", "\x00nul\x7f\x1b[31m",
    "line\\\nsplice", "end*", "/start",
]


@pytest.mark.parametrize("text", HOSTILE)
def test_string_literal_is_one_line_and_ascii(text):
    lit = c_escape(text, "string")
    assert lit.startswith('"') and lit.endswith('"') and "\n" not in lit
    assert all(" " <= c <= "~" for c in lit)
    inner = lit[1:-1]
    assert '"' not in inner.replace('\\"', "") and "??" not in inner


@pytest.mark.parametrize("text", HOSTILE)
def test_comment_text_cannot_close_or_open_a_comment(text):
    c = c_escape(text, "comment")
    assert "*/" not in f"/* {c} */"[2:-2] and "/*" not in f"/*{c}*/"[2:-2]
    assert "\n" not in c and all(" " <= ch <= "~" for ch in c)


def test_bad_context_and_type():
    with pytest.raises(ValueError):
        c_escape("x", "identifier")
    with pytest.raises(TypeError):
        c_escape(b"x", "string")


def _compile_and_print(cases: list[str], tmp_path) -> list[bytes]:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    body = []
    for i, t in enumerate(cases):
        body.append(f"/* {c_escape(t, 'comment')} */")
        body.append(f"static const char s{i}[] = {c_escape(t, 'string')}; /*{c_escape(t, 'comment')}*/")
    prints = "\n".join(f'    fwrite(s{i}, 1, sizeof s{i} - 1, stdout); putchar(0);' for i in range(len(cases)))
    src = "#include <stdio.h>\n" + "\n".join(body) + f"\nint main(void) {{\n{prints}\n    return 0;\n}}\n"
    (tmp_path / "t.c").write_text(src)
    r = subprocess.run([cc, "-std=c99", "-Wall", "-Werror", "-Wno-trigraphs", "-trigraphs", "-o",
                        str(tmp_path / "t"), str(tmp_path / "t.c")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr + src
    out = subprocess.run([str(tmp_path / "t")], capture_output=True).stdout
    return out.split(b"\0")[:-1]


def test_the_compiler_reads_back_every_byte(tmp_path):
    cases = [t for t in HOSTILE if "\x00" not in t]
    assert _compile_and_print(cases, tmp_path) == [t.encode() for t in cases]


@settings(max_examples=1, deadline=None)
@given(st.lists(st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=30),
                min_size=60, max_size=60))
def test_random_text_round_trips_through_the_compiler(tmp_path_factory, texts):
    tmp = tmp_path_factory.mktemp("cesc")
    assert _compile_and_print(texts, tmp) == [t.encode() for t in texts]
