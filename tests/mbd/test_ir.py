"""The closed, typed step IR: op kinds, attribute schemas, immutable attrs, backend support."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from mbd.blocks import Constant, Gain, Step, UnitDelay
from mbd.builder import Builder
from mbd.compiler import component_interface, compile_model
from mbd.diagram import Component, Diagram
from mbd.errors import IRError, MbdError, UnsupportedOpError
from mbd.fixpt import Comparison, Overflow, Rounding
from mbd.ir import (C_CLOSED_LOOP_OPS, C_COMPONENT_OPS, FLOAT_FUNCTIONS, NO_DST, OP_ARITY, OP_KINDS, OP_SCHEMAS,
                    PYTHON_BACKEND_OPS, Op, OpKind, Param, State, StateKind, Var, check_supported)
from mbd.types import BOOLEAN, DOUBLE, INT16, parse_type

S16 = parse_type("sfix16_En8")
DOCS = Path("docs/ir.md")


def _convert(rnd: str, ovf: str = "saturate") -> Op:
    return Op("convert", Var(2, INT16), (Var(1, S16),), {"rnd": rnd, "ovf": ovf}, "m/conv")


# ----------------------------------------------------------------- equality and immutability
def test_two_converts_that_differ_only_in_rounding_are_different_ops():
    a, b = _convert("floor"), _convert("nearest")
    assert a != b                       # the old Op left attrs out of equality: a == b
    assert len({a, b}) == 2             # and out of hashing
    assert _convert("floor") == a and hash(_convert("floor")) == hash(a)


def test_two_converts_that_differ_only_in_overflow_are_different_ops():
    assert _convert("floor", "wrap") != _convert("floor", "saturate")


def test_attrs_are_immutable_and_sequences_become_tuples():
    op = Op("lookup1d", Var(2, INT16), (Var(1, INT16),),
            {"bp": [0, 10], "bp_type": INT16, "table": [5, 7], "table_type": INT16, "rnd": "floor"}, "m/lut")
    with pytest.raises(TypeError):
        op.attrs["rnd"] = "nearest"     # type: ignore[index]
    assert op.attrs["bp"] == (0, 10) and isinstance(op.attrs["bp"], tuple)
    assert isinstance(op.attrs["table"], tuple)
    hash(op)                            # hashable through its tuples


def test_a_string_kind_and_modes_become_enum_members_equal_to_the_strings():
    op = _convert("round", "wrap")
    assert op.kind is OpKind.CONVERT and op.kind == "convert"
    assert op.attrs["rnd"] is Rounding.ROUND and op.attrs["rnd"] == "round"
    assert op.attrs["ovf"] is Overflow.WRAP
    assert f"{op.attrs['rnd']}" == "round"   # printers format the value, not the member name


# ----------------------------------------------------------------- schema validation
@pytest.mark.parametrize("attrs, field, text", [
    ({"rnd": "up", "ovf": "saturate"}, "rnd", "'up' is not one of floor, ceiling"),
    ({"rnd": "floor", "ovf": "clip"}, "ovf", "'clip' is not one of saturate, wrap"),
    ({"rnd": "floor"}, "ovf", "missing"),
    ({"rnd": "floor", "ovf": "wrap", "n": 3}, "n", "unknown attribute"),
])
def test_a_convert_outside_its_schema_is_refused_naming_kind_attribute_and_block(attrs, field, text):
    with pytest.raises(IRError) as err:
        Op("convert", Var(2, INT16), (Var(1, S16),), attrs, "cruise/pi/conv")
    e = err.value
    assert isinstance(e, ValueError) and isinstance(e, MbdError)
    assert e.block_path == "cruise/pi/conv" and e.field == field
    msg = str(e)
    assert msg.startswith("cruise/pi/conv: op 'convert' attribute") and repr(field) in msg and text in msg


def test_cmp_op_must_be_a_comparison():
    with pytest.raises(IRError, match="attribute 'op'.*'=<' is not one of"):
        Op("cmp", Var(3, BOOLEAN), (Var(1, INT16), Var(2, INT16)), {"op": "=<"}, "m/rel")
    ok = Op("cmp", Var(3, BOOLEAN), (Var(1, INT16), Var(2, INT16)), {"op": "<="}, "m/rel")
    assert ok.attrs["op"] is Comparison.LE


def test_call_func_must_be_a_math_function_of_matching_arity():
    with pytest.raises(IRError, match="attribute 'func'"):
        Op("call", Var(2, DOUBLE), (Var(1, DOUBLE),), {"func": "erf"}, "m/f")
    with pytest.raises(IRError, match="takes 2 operand"):
        Op("call", Var(2, DOUBLE), (Var(1, DOUBLE),), {"func": "atan2"}, "m/f")


def test_unknown_kind_and_wrong_operands_and_dst_are_refused():
    with pytest.raises(IRError, match="m/x: op 'frobnicate': unknown IR op kind"):
        Op("frobnicate", Var(1, INT16), (), {}, "m/x")
    with pytest.raises(IRError, match="takes 2 operand"):
        Op("add", Var(2, INT16), (Var(1, INT16),), {"rnd": "floor", "ovf": "wrap"}, "m/a")
    s = State(1, "x", INT16, 0, "discrete", "m/z")
    with pytest.raises(IRError, match="writes no var"):
        Op("update", Var(2, INT16), (Var(1, INT16),), {"state": s}, "m/z")
    with pytest.raises(IRError, match="needs a dst var"):
        Op("neg", None, (Var(1, INT16),), {"rnd": "floor", "ovf": "wrap"}, "m/n")
    with pytest.raises(IRError, match="attribute 'state'.*is not a State"):
        Op("state", Var(2, INT16), (), {"state": "x"}, "m/z")


def test_a_const_of_an_integer_type_holds_an_int():
    with pytest.raises(IRError, match="stored value of a int16 must be an int"):
        Op("const", Var(1, INT16), (), {"value": 1.5}, "m/c")
    assert Op("const", Var(1, DOUBLE), (), {"value": 1.5}).attrs["value"] == 1.5


def test_a_state_kind_is_a_state_kind():
    assert State(1, "x", DOUBLE, 0.0, "continuous", "m/i").kind is StateKind.CONTINUOUS
    with pytest.raises(IRError, match="m/i: state 'x': kind 'analog'"):
        State(1, "x", DOUBLE, 0.0, "analog", "m/i")


def test_the_ir_is_closed_every_kind_has_a_schema_and_an_arity():
    assert set(OP_SCHEMAS) == set(OpKind) == set(OP_ARITY)
    assert set(OP_KINDS) == {k.value for k in OpKind}
    assert NO_DST == {OpKind.UPDATE, OpKind.DERIVATIVE}
    assert set(FLOAT_FUNCTIONS.values()) == {1, 2}


def test_every_op_a_builder_emits_passes_its_schema():
    """The builder API covers every value-producing kind; each emitted op is valid (it exists)."""
    b = Builder()
    b.origin = "m/blk"
    x, y = b.const(1.0, S16), b.const(-2.0, S16)
    b.add(x, y, S16), b.sub(x, y, S16, "nearest", "wrap"), b.mul(x, y, S16), b.div(x, y, S16)
    b.neg(x, S16), b.abs(x, S16), b.min(x, y, S16), b.max(x, y, S16), b.shift(x, 2, S16)
    c = b.cmp(">=", x, y)
    b.select(b.xor(b.or_(b.and_(c, c), c), b.not_(c)), x, y)
    b.lookup1d(x, [0, 1], [2, 3], S16, S16, S16)
    b.lookup2d(x, y, [0, 1], [0, 1], [[0, 1], [2, 3]], S16, S16, S16, S16)
    b.call("atan2", x, y), b.time(major=True), b.emit_input("u", S16)
    b.read(b.state("z", S16, 0.5))
    kinds = {op.kind for op in b.ops}
    assert kinds >= set(OpKind) - {OpKind.PARAM, OpKind.UPDATE, OpKind.DERIVATIVE}


# ----------------------------------------------------------------- backends
def _component_with_time() -> Component:
    c = Component("timed", 0.01)
    y = c.outport("y", "double")
    c.connect(c.add(Step(0.5), "step"), y)
    return c


def test_check_supported_names_the_backend_the_op_and_every_block():
    p = compile_model(_component_with_time(), "fixed")
    with pytest.raises(UnsupportedOpError) as err:
        check_supported(p, C_COMPONENT_OPS, "C component printer")
    e = err.value
    assert e.block_path == "timed/step" and e.field == "time" and e.backend == "C component printer"
    assert str(e).startswith("timed/step: the C component printer does not support the IR op 'time'")
    check_supported(p, PYTHON_BACKEND_OPS, "Python backend")   # the Python backend runs it


def test_the_c_closed_loop_refuses_a_program_with_inputs_before_printing():
    from codegen.closedloop import print_closed_loop
    c = Component("unit", 0.01)
    u, y = c.inport("u", "int16"), c.outport("y", "int16")
    c.connect(u, c.add(UnitDelay(0.0, "int16"), "z"), y)
    with pytest.raises(UnsupportedOpError, match=r"^unit/u: the C closed loop does not support the IR op 'input'"):
        print_closed_loop(component_interface(c).program)


def test_the_c_component_printer_refuses_continuous_code_before_printing():
    from codegen.cprint import print_component
    from mbd.blocks import Integrator
    d = Diagram("plant")
    out = d.outport("y")
    i = d.add(Integrator(0.0), "i")
    d.connect(d.add(Constant(1.0), "one"), i, out)
    with pytest.raises(UnsupportedOpError, match=r"^plant/i: the C component printer does not support the IR op "
                                                  r"'derivative'"):
        print_component(compile_model(d, "fixed"))


def _doc_table() -> dict[str, list[str]]:
    text = DOCS.read_text()
    section = text.split("## Operations", 1)[1].split("\n## ", 1)[0]
    rows: dict[str, list[str]] = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 6 and cells[0].startswith("`"):
            for kind in re.findall(r"`(\w+)`", cells[0]):
                rows[kind] = cells
    return rows


def test_docs_op_table_lists_every_kind_with_its_schema_and_backends():
    rows = _doc_table()
    assert set(rows) == {k.value for k in OpKind}
    for kind in OpKind:
        cells = rows[kind.value]
        attrs = re.findall(r"`(\w+)`", cells[1])
        assert attrs == [a.name for a in OP_SCHEMAS[kind]], kind
        marks = cells[3:6]
        for mark, ops in zip(marks, (PYTHON_BACKEND_OPS, C_COMPONENT_OPS, C_CLOSED_LOOP_OPS)):
            assert (mark == "yes") == (kind in ops), (kind, marks)


def test_a_calibration_param_op_carries_its_param():
    prm = Param("g/k", S16, 1.0, 256, "m/g")
    op = Op("param", Var(1, S16), (), {"param": prm}, "m/g")
    assert op.attrs["param"] is prm
    g = Gain(2.0, tunable=True)
    d = Diagram("m")
    out = d.outport("y")
    d.connect(d.add(Constant(1.0), "c"), d.add(g, "g"), out)
    p = compile_model(d)
    assert [op.attrs["param"].name for c in p.blocks for op in c.output_ops if op.kind == "param"] == ["m/g/k"]


# ----------------------------------------------------------------- vocabularies, defined once
def test_the_vocabularies_are_enums_equal_to_their_strings():
    assert [m.value for m in Rounding] == ["floor", "ceiling", "zero", "nearest", "round", "convergent"]
    assert [m.value for m in Overflow] == ["saturate", "wrap"]
    assert [m.value for m in Comparison] == ["==", "!=", "<", "<=", ">", ">="]
    assert "wrap" in Overflow.__members__.values() and Rounding("nearest") is Rounding.NEAREST
    from mbd.compiler import MODES
    from mbd.ir import CompileMode
    assert MODES == ("float", "fixed") and "fixed" in MODES and CompileMode("float") is CompileMode.FLOAT


def test_the_copies_elsewhere_derive_from_the_one_definition():
    from codegen.inspect import _MATH_FUNCTIONS, _MATH_FUNCTIONS_2
    from difftest import fuzz
    from mbd.blocks import MathFunction
    assert set(_MATH_FUNCTIONS) - {"fabs"} == {f for f, n in FLOAT_FUNCTIONS.items() if n == 1}
    assert set(_MATH_FUNCTIONS_2) - {"fmod"} == {f for f, n in FLOAT_FUNCTIONS.items() if n == 2}
    assert set(MathFunction.FUNCTIONS) == set(FLOAT_FUNCTIONS) - {"floor", "ceil"}
    assert fuzz.ROUNDINGS == tuple(Rounding) and fuzz.OVERFLOWS == tuple(Overflow)
    assert all(type(m) is str for m in fuzz.ROUNDINGS)   # plain strings: specs print as reproducers


def test_constants_of_minus_zero_and_zero_are_different_ops():
    """1/x tells -0.0 from 0.0, so two consts of them are not the same op (review of issue 10:
    they compared and hashed equal); a NaN constant equals itself."""
    from mbd.ir import Op, OpKind, Var
    from mbd.types import DOUBLE
    v = Var(1, DOUBLE)
    neg, pos = Op(OpKind.CONST, v, (), {"value": -0.0}), Op(OpKind.CONST, v, (), {"value": 0.0})
    assert neg != pos and neg.attrs != pos.attrs
    nan = float("nan")
    assert Op(OpKind.CONST, v, (), {"value": nan}) == Op(OpKind.CONST, v, (), {"value": nan})
    assert hash(Op(OpKind.CONST, v, (), {"value": 1.0})) == hash(Op(OpKind.CONST, v, (), {"value": 1.0}))
