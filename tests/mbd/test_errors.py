"""The error hierarchy: which errors are ValueErrors, and that every error keeps the block path,
file and field at fault as attributes (not only in its text), set by the raisers that know them."""
from __future__ import annotations

import pytest

from mbd import errors as E
from mbd import fixpt
from mbd.blocks import Constant, DeadZone, Gain, Lookup1D, UnitDelay
from mbd.compiler import compile_model
from mbd.diagram import Component, Diagram
from mbd.errors import (AlgebraicLoopError, DataTypeError, DiagramError, MbdError, ParameterError,
                        SampleTimeError, UnconnectedInputError)
from mbd.types import parse_type

VALUE_ERRORS = {E.DataTypeError, E.ParameterError, E.IRError, E.UnsupportedExpressionError,
                E.RequirementError, E.ExpressionError, E.PlotError}


def test_exactly_the_bad_value_errors_are_value_errors():
    every = {c for c in vars(E).values() if isinstance(c, type) and issubclass(c, MbdError)}
    assert {c for c in every if issubclass(c, ValueError)} == VALUE_ERRORS
    assert not issubclass(DiagramError, ValueError) and not issubclass(E.SilError, ValueError)
    assert issubclass(E.BlockClassError, TypeError)


def test_every_error_has_the_three_attributes():
    e = MbdError("boom")
    assert (e.block_path, e.file, e.field) == (None, None, None) and str(e) == "boom"
    e = DiagramError("bad", "m/x", field="dtype")
    assert (e.block_path, e.path, e.field, str(e)) == ("m/x", "m/x", "dtype", "m/x: bad")


def _gain_model(**gain) -> Diagram:
    d = Diagram("m")
    out = d.outport("y")
    d.connect(d.add(Constant(1.0), "c"), d.add(Gain(2.0, **gain), "g"), out)
    return d


def test_a_bad_rounding_mode_names_block_and_field():
    with pytest.raises(ParameterError) as err:
        compile_model(_gain_model(rnd="upward"))
    assert err.value.block_path == "m/g" and err.value.field == "rnd"
    assert str(err.value).startswith("m/g: unknown rounding mode 'upward'")
    with pytest.raises(ValueError):     # a bad value is also a ValueError
        compile_model(_gain_model(ovf="clip"))


def test_check_rounding_and_overflow_name_their_field():
    with pytest.raises(DataTypeError) as err:
        fixpt.check_rounding("up")
    assert err.value.field == "rnd"
    with pytest.raises(DataTypeError) as err:
        fixpt.check_overflow("clip")
    assert err.value.field == "ovf"
    assert fixpt.check_rounding("floor") is fixpt.Rounding.FLOOR


def test_a_bad_parameter_names_block_and_parameter():
    d = Diagram("m")
    out = d.outport("y")
    d.connect(d.add(Constant(1.0), "c"), d.add(DeadZone(float("nan"), 1.0), "dz"), out)
    with pytest.raises(ParameterError) as err:
        compile_model(d)
    assert (err.value.block_path, err.value.field) == ("m/dz", "lower")


def test_an_unrepresentable_table_value_names_block_and_field():
    d = Diagram("m")
    out = d.outport("y")
    d.connect(d.add(Constant(1.0), "c"), d.add(Lookup1D([0, 1], [0, 1000], table_type="sfix8_En4"), "lut"), out)
    with pytest.raises(ParameterError) as err:
        compile_model(d)
    assert (err.value.block_path, err.value.field) == ("m/lut", "table value")


def test_a_bad_type_name_names_block_and_field():
    with pytest.raises(ParameterError) as err:
        Diagram("m").add(Gain(1.0, dtype="sfix99"), "g")
    assert err.value.field == "dtype"
    with pytest.raises(DataTypeError):
        parse_type("sfix99")


def test_diagram_errors_keep_the_block_path():
    d = Diagram("m")
    out = d.outport("y")
    d.connect(d.add(Gain(2.0), "g"), out)
    with pytest.raises(UnconnectedInputError) as err:
        compile_model(d)
    assert err.value.block_path == "m/g"


def test_an_algebraic_loop_keeps_its_blocks_and_the_first_as_block_path():
    d = Diagram("m")
    g1, g2 = d.add(Gain(1.0, dtype="double"), "g1"), d.add(Gain(1.0, dtype="double"), "g2")
    d.connect(g1, g2)
    d.connect(g2, g1)
    d.log(g1.out.y, name="y")
    with pytest.raises(AlgebraicLoopError) as err:
        compile_model(d)
    assert set(err.value.blocks) == {"m/g1", "m/g2"} and err.value.block_path in err.value.blocks


def test_a_sample_time_conflict_keeps_the_block_path():
    d = Diagram("m")
    z = d.add(UnitDelay(0.0, sample_time=0.01), "z")
    z2 = d.add(UnitDelay(0.0, sample_time=0.03), "z2")
    d.connect(d.add(Constant(1.0), "c"), z, z2)
    d.log(z2.out.y, name="y")
    with pytest.raises(SampleTimeError) as err:
        compile_model(d)
    assert err.value.block_path == "m/z2"


def test_an_out_of_range_state_initial_value_names_block_and_state():
    c = Component("c", 0.01)
    u, y = c.inport("u", "sfix8_En4"), c.outport("y", "sfix8_En4")
    c.connect(u, c.add(UnitDelay(100.0, "sfix8_En4"), "z"), y)
    with pytest.raises(ParameterError) as err:
        compile_model(c, "fixed")
    assert (err.value.block_path, err.value.field) == ("c/z", "x")


def test_a_requirement_error_keeps_file_and_field(tmp_path):
    from vmodel.requirements import load_requirements
    f = tmp_path / "feature.yaml"
    f.write_text("requirements:\n  - id: X-1\n    text: t\n")     # no 'feature:' field
    with pytest.raises(E.RequirementError) as err:
        load_requirements(f)
    assert err.value.file is not None and err.value.file.endswith("feature.yaml")
    assert err.value.field == "feature"
    assert isinstance(err.value, ValueError)


def test_an_output_folder_error_keeps_the_folder_as_file(tmp_path):
    from mbd.files import check_replaceable
    target = tmp_path / "out"
    target.write_text("not a folder")
    with pytest.raises(E.OutputFolderError) as err:
        check_replaceable(target)
    assert err.value.file == str(target)
