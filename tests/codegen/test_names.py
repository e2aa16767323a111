"""Model names and texts cannot break or inject into the generated C.

The reference is the C compiler itself: every sanitized identifier is declared as a struct member, a
file-scope variable and a local next to the standard headers the generated code includes, and every
cleaned comment is placed between code that must survive it, then compiled with the strict flags.
"""
import re
import shutil
import subprocess

import pytest

from codegen.names import (C_KEYWORDS, MAX_IDENTIFIER_LENGTH, RESERVED_NAMES, NameTable, c_comment,
                           c_identifier, is_c_identifier, is_safe_identifier)

STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Wsign-conversion", "-Wshadow",
          "-Wcast-qual", "-Wundef", "-Werror"]

HOSTILE = [
    "a*/ evil(); /*b", "int", "__x", "_X", "9lives", "", '"', 'say "hi"', "x" * 500, "y" * 500 + "z",
    "Geschwindigkeit_\u00fc", "\u03b8_ref", "\u901f\u5ea6", "\U0001F697 car", "m/s\u00b2", "mbd_sat_i32",
    "MBD_ARITHMETIC_SHIFT", "INT32_MAX", "bool", "true", "NULL", "main", "sin", "int16_t", "_Bool",
    "static_assert", "a b\tc\nd", "a__b", "___", "-", "0", "??/", "\\", "#define x 1", "x;y", "restrict",
    "\x00\x07\x1b[31m", "a\u0301", "\u00c5ngstr\u00f6m", "_", "__LINE__", "errno", "mbd",
]


@pytest.mark.parametrize("name", HOSTILE)
def test_identifier_is_valid_safe_and_idempotent(name):
    ident = c_identifier(name)
    assert re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", ident), ident
    assert is_c_identifier(ident) and is_safe_identifier(ident)
    assert ident not in RESERVED_NAMES and "__" not in ident
    assert not ident.lower().startswith("mbd_")
    assert len(ident) <= MAX_IDENTIFIER_LENGTH
    assert c_identifier(ident) == ident
    assert c_identifier(name) == ident  # deterministic


@pytest.mark.parametrize("name, expected", [
    ("a*/ evil(); /*b", "a_evil_b"), ("int", "int_"), ("__x", "x"), ("_X", "X"), ("9lives", "n_9lives"),
    ("", "unnamed"), ('"', "unnamed"), ('say "hi"', "say_hi"), ("\u03b8_ref", "theta_ref"),
    ("Geschwindigkeit_\u00fc", "Geschwindigkeit_u"), ("\u901f\u5ea6", "u901f_u5ea6"),
    ("mbd_sat_i32", "n_mbd_sat_i32"), ("MBD_X", "n_MBD_X"), ("INT32_MAX", "INT32_MAX_"), ("bool", "bool_"),
    ("a__b", "a_b"), ("v_ref", "v_ref"), ("pi/kp", "pi_kp"), (None, "unnamed"), ("mbd", "n_mbd"),
])
def test_identifier_spelling(name, expected):
    assert c_identifier(name) == expected


def test_every_keyword_is_renamed():
    for kw in C_KEYWORDS:
        ident = c_identifier(kw)
        assert ident not in C_KEYWORDS and is_safe_identifier(ident), kw


def test_long_names_are_cut_and_stay_distinct():
    a, b = c_identifier("x" * 500 + "a"), c_identifier("x" * 500 + "b")
    assert len(a) == len(b) == MAX_IDENTIFIER_LENGTH and a != b
    assert len(c_identifier("x" * 500, max_len=31)) == 31


def test_name_table_suffixes_are_deterministic():
    t = NameTable()
    assert [t.add(n) for n in ("a", "a", "a", "a_2", "int", "int", "a b")] == \
        ["a", "a_2", "a_3", "a_2_2", "int_", "int_2", "a_b"]
    assert "a_3" in t and "b" not in t and len(t) == 7
    assert [NameTable().add(n) for n in ("a", "a")] == ["a", "a"]  # fresh scope, fresh names


def test_name_table_reserved_and_case():
    t = NameTable(reserved=("s", "cal", "in", "out"))
    assert [t.add(n) for n in ("s", "in", "x")] == ["s_2", "in_2", "x"]
    t = NameTable(case_insensitive=True)
    assert [t.add(n) for n in ("Speed", "speed", "SPEED")] == ["Speed", "speed_2", "SPEED_3"]
    assert "sPeEd" in t


def test_name_table_long_names_keep_the_limit():
    t = NameTable(max_len=20)
    names = [t.add("y" * 100) for _ in range(12)]
    assert len(set(names)) == 12 and all(len(n) <= 20 and is_safe_identifier(n) for n in names)


COMMENTS = HOSTILE + [
    "*/", "/*", "**/", "*//*", "/**/", "*\\/", "???/", "??=define", "? ?", "end\\", "end\\\\", "line1\nline2\r\n",
    "tab\there", "\u00b5s and \u00b0C and \u2126", "// line comment", "*/ int injected = 1; /*",
    "*" * 40 + "/", "?" * 7 + "/", "x\u2028y\u2029z", "\x7f\x80\x9f", "\ufeffbom",
]


@pytest.mark.parametrize("text", COMMENTS)
def test_comment_cannot_end_nest_or_splice(text):
    s = c_comment(text)
    assert "*/" not in s and "/*" not in s and "??" not in s and "\\" not in s
    assert all(" " <= ch <= "~" for ch in s), s
    assert s == s.strip() and "  " not in s
    assert c_comment(s) == s


def test_comment_keeps_readable_text():
    assert c_comment("speed [m/s], \u00b1 2 \u00b0C") == "speed [m/s], +/- 2 degC"
    assert c_comment("a*/ evil(); /*b") == "a* / evil(); / *b"
    assert c_comment("two\nlines") == "two lines"
    assert c_comment("\u03b8 in rad") == "theta in rad"
    assert c_comment(None) == ""


def _compile(tmp_path, source: str, name: str = "t.c") -> subprocess.CompletedProcess:
    src = tmp_path / name
    src.write_text(source, encoding="ascii")
    return subprocess.run(["gcc", *STRICT, "-c", str(src), "-o", str(tmp_path / "t.o")],
                          capture_output=True, text=True)


@pytest.mark.tools("gcc")
@pytest.mark.sil
def test_sanitized_names_compile_everywhere_a_name_goes(tmp_path):
    members, table = [], NameTable()
    for name in HOSTILE:
        members.append(table.add(name))
    decl = "\n".join(f"    int {m};" for m in members)
    uses = " + ".join(f"v.{m}" for m in members)
    locals_ = "\n".join(f"    const int {m} = v.{m};" for m in members)
    globals_ = "\n".join(f"int {m}_g;" for m in members)
    sums = " + ".join(members)
    src = f"""#include <limits.h>
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
typedef struct {{
{decl}
}} hostile_t;
{globals_}
int hostile_sum(hostile_t v);
int hostile_sum(hostile_t v)
{{
{locals_}
    return ({uses}) + ({sums});
}}
"""
    r = _compile(tmp_path, src)
    assert r.returncode == 0, r.stderr


@pytest.mark.tools("gcc")
@pytest.mark.sil
def test_cleaned_comments_cannot_inject_code(tmp_path):
    # every line: a cleaned comment between two declarations; -std=c99 makes gcc honour trigraphs,
    # so a surviving "??/" would splice the next line into the comment and lose a declaration
    lines = []
    for i, text in enumerate(COMMENTS):
        lines.append(f"int before_{i}; /* {c_comment(text)} */ int after_{i};")
        lines.append(f"/* {c_comment(text)} */")
    refs = " + ".join(f"before_{i} + after_{i}" for i in range(len(COMMENTS)))
    src = "\n".join(lines) + f"\nint total(void);\nint total(void) {{ return {refs}; }}\n"
    r = _compile(tmp_path, src)
    assert r.returncode == 0, r.stderr
    nm = shutil.which("nm")
    if nm:
        syms = subprocess.run([nm, str(tmp_path / "t.o")], capture_output=True, text=True).stdout
        assert "evil" not in syms and "injected" not in syms
        assert all(f"after_{i}" in syms for i in range(len(COMMENTS)))


@pytest.mark.tools("gcc")
@pytest.mark.sil
def test_the_raw_texts_would_break_the_code(tmp_path):
    # the reference for the test above: without cleaning, the same texts do break the C
    r = _compile(tmp_path, "int a; /* a*/ evil(); /*b */ int b;\n")
    assert r.returncode != 0
    r = _compile(tmp_path, "int a; /* ??/\n*/ int b;\nint c(void);\nint c(void) { return a + b; }\n")
    assert r.returncode != 0
