"""A bad data type string names the place: the block path (a port's, a block's), the field and the
string itself, as the message and as the error's attributes (mbd.errors)."""
from __future__ import annotations

import pytest

from mbd.blocks import Constant, DiscretePID, Gain, Sum
from mbd.diagram import Component, Diagram, Inport
from mbd.errors import DataTypeError, MbdError, ParameterError
from mbd.types import parse_type


def test_parse_type_names_the_string():
    with pytest.raises(DataTypeError, match=r"data type 'sfix99_En3': word length 99 out of range 1\.\.32"):
        parse_type("sfix99_En3")
    with pytest.raises(DataTypeError, match=r"^ufix8_En2000: fraction length 2000"):
        parse_type("ufix8_En2000")


@pytest.mark.parametrize("make, path, field, text", [
    (lambda c: c.inport("speed", "sfix99_En3"), "ctl/speed", "dtype", "inport dtype: data type 'sfix99_En3'"),
    (lambda c: c.outport("u", "sfix16_En9999"), "ctl/u", "dtype", "outport dtype: sfix16_En9999: fraction length"),
    (lambda c: c.inport("v", "fix16"), "ctl/v", "dtype", "unknown data type 'fix16'"),
])
def test_ports_name_their_block_path(make, path, field, text):
    top = Diagram("car")
    c = top.add(Component("ctl", 0.01), "ctl")
    with pytest.raises(DataTypeError) as e:
        make(c)
    msg = str(e.value)
    assert msg.startswith(f"car/{path}: ") and text in msg
    assert e.value.block_path == f"car/{path}" and e.value.field == field
    assert "ctl" not in c.children or path.split("/")[-1] not in c.children   # nothing half-added


def test_a_standalone_inport_names_itself():
    with pytest.raises(DataTypeError) as e:
        Inport("speed", "sfix99_En3")
    assert e.value.block_path == "speed" and "'sfix99_En3'" in str(e.value)


@pytest.mark.parametrize("make, name, field, string", [
    (lambda: Gain(2.0, dtype="sfix99", name="kp"), "kp", "dtype", "sfix99"),
    (lambda: Gain(2.0, param_type="sfix16_Enx", name="kp"), "kp", "param_type", "sfix16_Enx"),
    (lambda: Sum("+-", acc_type="sfix40_En8", name="err"), "err", "acc_type", "sfix40_En8"),
    (lambda: Constant(1.0, dtype="ufix0", name="k"), "k", "dtype", "ufix0"),
    (lambda: DiscretePID(kp=1.0, ki=1.0, acc_type="sfix33_En20", name="pi"), "pi", "acc_type", "sfix33_En20"),
])
def test_block_type_parameters_name_block_field_and_string(make, name, field, string):
    with pytest.raises(ParameterError) as e:
        make()
    msg = str(e.value)
    assert msg.startswith(f"{name}: {field}: ") and repr(string) in msg
    assert e.value.block_path == name and e.value.field == field and isinstance(e.value, MbdError)
