"""The C AST (codegen.cast) and the printer's nodes (codegen.cprint._Printer)."""
from __future__ import annotations

import pytest

import codegen.cprint as cprint
from codegen.cast import (CAssign, CBinary, CCall, CCast, CComment, CDecl, CFunction, CIdent, CIf, CLiteral,
                          CMember, CParam, CParen, CTernary, CUnary, Trace, Writer, expr_text, is_atom, stmt_lines,
                          substitute)
from mbd.errors import CodegenError
from mbd.ir import Op, Var
from mbd.types import parse_type


# ===================================================================== rendering
def test_expressions_render_without_inferred_parentheses():
    a, b = CIdent("a"), CMember("in", "b")
    assert expr_text(CBinary("+", a, b)) == "a + in->b"
    assert expr_text(CCast("int32_t", a)) == "(int32_t)a"
    assert expr_text(CCast("int32_t", CBinary("+", a, b))) == "(int32_t)(a + in->b)"
    assert expr_text(CCast("float", a, wrap="always")) == "(float)(a)"
    assert expr_text(CCast("int16_t", CCall("f", (a,)), wrap="never")) == "(int16_t)f(a)"
    assert expr_text(CTernary(CUnary("!", a), CParen(b), CLiteral("0", 0))) == "!a ? (in->b) : 0"
    assert is_atom(CLiteral("40000u", 40000)) and not is_atom(CLiteral("INT32_C(-5)", -5))
    assert not is_atom(CLiteral("-5", -5)) and is_atom(b)


def test_statements_and_a_function_record_their_positions():
    body = (CComment("c/g [R-1]", Trace("c/g", "output", ("R-1",))),
            CDecl("int16_t", "g_y", CMember("in", "u"), note="copy"),
            CIf(CIdent("g_y"), (CAssign(CMember("out", "y"), CIdent("g_y")),)),
            CComment("plain"))
    fn = CFunction("void", "c_step", (CParam("c_state_t *", "s"), CParam("const c_in_t *", "in"),
                                      CParam("c_out_t *", "out")), body, wrap_after=1)
    w = Writer()
    w.text("/* header */\n\n")
    w.function(fn)
    assert w.render().splitlines() == [
        "/* header */", "",
        "void c_step(c_state_t *s,",
        "            const c_in_t *in, c_out_t *out)",
        "{",
        "    /* c/g [R-1] */",
        "    const int16_t g_y = in->u;  /* copy */",
        "    if (g_y) {",
        "        out->y = g_y;",
        "    }",
        "    /* plain */",
        "}"]
    (span,) = w.positions.functions
    assert (span.name, span.line, span.body_start, span.body_end) == ("c_step", 3, 6, 12)
    (traced,) = w.positions.traced
    assert (traced.line, traced.function, traced.block, traced.requirements) == (6, "c_step", "c/g", ("R-1",))
    assert fn.reads() == frozenset({"in", "out"})


def test_substitute_replaces_whole_subexpressions_only():
    old, new = CIdent("x"), CMember("s", "held_x")
    e = CBinary("+", CCast("int32_t", old), CCall("f", (CIdent("xx"), old)))
    assert expr_text(substitute(e, {old: new})) == "(int32_t)s->held_x + f(xx, s->held_x)"
    assert stmt_lines(CDecl("int", "i", None, const=False), 1) == ["    int i;"]


# ===================================================================== the printer's methods
def test_every_op_kind_has_a_print_method():
    cprint.check_printer_complete(cprint._Printer)
    assert all(callable(getattr(cprint._Printer, f"_print_{k}", None)) for k in cprint.op_kinds())
    assert "add" in cprint.op_kinds() and "lookup2d" in cprint.op_kinds()


def test_a_printer_lacking_a_kind_is_refused():
    kinds = cprint.op_kinds()
    incomplete = type("Incomplete", (), {f"_print_{k}": (lambda self, op: None) for k in kinds if k != "xor"})
    with pytest.raises(CodegenError, match=r"Incomplete has no C printing for IR op kind\(s\) xor"):
        cprint.check_printer_complete(incomplete)


def test_a_saturating_add_is_a_node_carrying_the_output_range():
    """sfix16_En4 + sfix16_En4 -> sfix16_En4: the exact sum spans [-65536, 65534] (twice the type's
    range), which int16 cannot hold, so it is computed in int32_t and saturated to [-32768, 32767]."""
    t = parse_type("sfix16_En4")
    a, b, d = Var(1, t, "a"), Var(2, t, "b"), Var(3, t, "y")
    pr = cprint._Printer({1: "a", 2: CMember("in", "b")})
    node = pr.node(Op("add", d, (a, b), {"rnd": "floor", "ovf": "saturate"}, "c/sum"))
    assert isinstance(node, CCast) and node.ctype == "int16_t"
    call = node.operand
    assert isinstance(call, CCall) and call.func == "mbd_sat_i32"
    assert [x.value for x in call.args[1:]] == [-(1 << 15), (1 << 15) - 1]
    assert expr_text(node) == "(int16_t)mbd_sat_i32(((int32_t)a + (int32_t)in->b), INT32_C(-32768), 32767)"
    assert pr.helpers == {"mbd_sat_i32"} and pr.expr(Op("add", d, (a, b), {"rnd": "floor", "ovf": "saturate"})) \
        == expr_text(node)


def test_an_add_whose_range_fits_is_not_saturated():
    """sfix8_En0 + sfix8_En0 -> sfix16_En0: [-256, 254] fits int16, no helper (as mbd.fixpt elides it)."""
    s8, s16 = parse_type("sfix8_En0"), parse_type("sfix16_En0")
    pr = cprint._Printer({1: "a", 2: "b"})
    node = pr.node(Op("add", Var(3, s16), (Var(1, s8), Var(2, s8)), {"rnd": "floor", "ovf": "saturate"}))
    assert expr_text(node) == "(int16_t)((int32_t)a + (int32_t)b)" and pr.helpers == set()


def test_const_is_a_literal_with_its_type_and_stored_value():
    t = parse_type("sfix16_En8")
    node = cprint._Printer({}).node(Op("const", Var(1, t), (), {"value": -384}))
    assert isinstance(node, CLiteral) and node.value == -384 and node.type == t
    assert node.text == "(int16_t)-384"


# ===================================================================== statements of a step body
def test_block_comment_traces_its_block_and_sorted_ids():
    c = cprint.block_comment("c/pi", "update", ["B-2", "A-1", "A-1"])
    assert stmt_lines(c) == ["/* c/pi (update) [A-1, B-2] */"]
    assert c.trace == Trace("c/pi", "update", ("A-1", "B-2"))
    assert stmt_lines(cprint.block_comment("c/e", "output")) == ["/* c/e */"]


# ===================================================================== a profile without int64_t
def _no_int64():
    from dataclasses import replace

    from codegen.profiles import HOST_X86_64
    return replace(HOST_X86_64, name="host_no_int64", has_int64=False)


def test_a_profile_without_int64_prints_a_wide_op_through_the_32_bit_helpers():
    """cruise_ctrl's PI adds two sfix32_En24 values: the exact sum needs 33 bits, an int64_t on a
    profile that has one, the runtime's mbd_wide (two uint32_t words) on one that has not
    (bit-exactness: tests/codegen/test_no_int64.py)."""
    from mbd.compiler import component_interface
    from models.ecus import ECUS

    program = component_interface(ECUS["adas"].components[0].build(), "fixed").program
    code = cprint.print_component(program, _no_int64())
    text = "\n".join(ln for r in code.rates for st in r.body for ln in stmt_lines(st))
    assert "mbd_wide_add(mbd_wide_of_i32(" in text and "mbd_wide_add" in code.helpers
    assert "int64" not in text and "_i64" not in text and "INT64" not in text


def test_a_profile_without_int64_prints_32_bit_code_unchanged():
    """A gain of sfix16_En8 by a ufix16_En15 calibration: the product and its shift fit 32 bits."""
    from mbd.compiler import component_interface
    # a sibling test module: pytest's default (prepend) import mode puts this folder on sys.path
    from test_package import gain_component

    program = component_interface(gain_component(), "fixed").program
    with_int64 = cprint.print_component(program, None)
    without = cprint.print_component(program, _no_int64())
    assert without == with_int64
    text = "\n".join(ln for r in without.rates for st in r.body for ln in stmt_lines(st))
    assert "int64" not in text and "_i64" not in text and "INT64" not in text


def test_a_struct_member_carries_the_stored_value_and_type_of_its_initializer():
    from codegen.ccode import CField

    t = parse_type("ufix16_En15")
    f = CField("kp", "uint16_t", "", init=cprint.literal(40000, t))
    assert f.init == "(uint16_t)40000u" and f.stored == 40000 and f.dtype == t
    assert CField("x", "int16_t", "", init="0").stored is None
