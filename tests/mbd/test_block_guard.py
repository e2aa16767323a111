"""A Block subclass whose API contradicts its kind is refused when the class is defined
(``Block.__init_subclass__``), and an instance whose declarations contradict each other when it is
added to a diagram (``Block.check_declarations``)."""
from __future__ import annotations

import pytest

from mbd import blocks
from mbd.block import Block, CheckContext, Checked, Port
from mbd.diagram import Diagram
from mbd.errors import BlockClassError, DiagramError


def test_a_well_formed_block_class_is_accepted():
    class Twice(Block):
        """y = 2 u."""

        def output(self, b, u):
            return {"y": b.add(u["u"], u["u"], b.out_type("y"))}

        def check(self, ctx: CheckContext) -> Checked:
            return Checked()

    assert Twice().output_types({}) == {}


def test_a_subclass_of_a_library_block_is_guarded_too():
    class Doubling(blocks.Gain):
        """A Gain of 2."""

        def __init__(self) -> None:
            super().__init__(2.0)

    assert Doubling().k == 2.0
    with pytest.raises(BlockClassError, match="defines output and so needs a docstring"):
        class Undocumented(blocks.Gain):
            def output(self, b, u):
                return super().output(b, u)


def test_a_preset_of_a_library_block_needs_no_docstring_of_its_own():
    """A subclass that only fixes parameters inherits its parent's semantics (review of issue 10:
    this usual pattern was refused)."""
    class HalfGain(blocks.Gain):
        def __init__(self, **kw) -> None:
            super().__init__(0.5, **kw)

    assert HalfGain().k == 0.5


def test_the_block_library_imports_under_python_OO():
    """``python -OO`` strips docstrings: the guard cannot ask for them there."""
    import subprocess
    import sys
    r = subprocess.run([sys.executable, "-OO", "-c", "import mbd.blocks, mbd.compiler; print('ok')"],
                       capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr


def test_a_block_without_a_docstring_is_refused():
    with pytest.raises(BlockClassError, match="needs a docstring"):
        class Silent(Block):
            def output(self, b, u):
                return {}


def test_a_continuous_block_without_derivatives_is_refused():
    with pytest.raises(BlockClassError, match="has continuous_states but defines no derivatives"):
        class Leaky(Block):
            """dx/dt = -x, forgotten."""

            continuous_states = True

            def output(self, b, u):
                return {}


def test_a_continuous_block_with_a_discrete_update_is_refused():
    with pytest.raises(BlockClassError, match="continuous_states but defines a discrete update"):
        class Mixed(Block):
            """x' = u and a discrete update."""

            continuous_states = True

            def output(self, b, u):
                return {}

            def derivatives(self, b, u):
                pass

            def update(self, b, u):
                pass


def test_a_continuous_rate_transition_is_refused():
    with pytest.raises(BlockClassError, match="a rate transition cannot have continuous states"):
        class Odd(Block):
            """Contradictory."""

            continuous_states = True
            rate_transition = True

            def output(self, b, u):
                return {}

            def derivatives(self, b, u):
                pass


@pytest.mark.parametrize("method, source", [
    ("output", "def output(self, b):\n    return {}"),
    ("output", "def output(self, b, u, extra):\n    return {}"),
    ("update", "def update(self, u):\n    pass"),
    ("derivatives", "def derivatives(self):\n    pass"),
    ("check", "def check(self):\n    return None"),            # the pre-CheckContext signature
    ("output_types", "def output_types(self):\n    return {}"),
])
def test_a_lowering_method_with_the_wrong_parameters_is_refused(method, source):
    ns: dict = {}
    exec(source, ns)
    body = {"__doc__": "A block with a wrong signature.", method: ns[method]}
    if method != "output":
        body["output"] = lambda self, b, u: {}
    with pytest.raises(BlockClassError, match=rf"{method} must take \(self, "):
        type("Wrong", (Block,), body)


def test_a_concrete_block_without_output_is_refused_but_a_private_base_is_not():
    with pytest.raises(BlockClassError, match="defines no output"):
        class Nothing(Block):
            """Forgot its lowering."""

    class _Base(Block):
        """A shared base; subclasses define output."""

    class Concrete(_Base):
        """y = u."""

        def output(self, b, u):
            return {"y": u["u"]}


def test_a_class_flag_must_be_a_bool():
    with pytest.raises(BlockClassError, match="time_dependent must be a bool"):
        class Flagged(Block):
            """A flag set to a string."""

            time_dependent = "yes"

            def output(self, b, u):
                return {}


def test_the_error_is_a_type_error_naming_the_class():
    with pytest.raises(TypeError) as err:
        class Nameless(Block):
            def output(self, b, u):
                return {}
    assert isinstance(err.value, BlockClassError)
    assert "Nameless" in str(err.value) and err.value.field.endswith("Nameless")


# ----------------------------------------------------------------- instance declarations
class _Declared(Block):
    """y = u, with declarations a test may break."""

    def __init__(self, inputs=("u",), outputs=("y",), feedthrough=None, sample_time=None):
        super().__init__(None, sample_time)
        self.inputs = [Port(n) for n in inputs]
        self.outputs = [Port(n) for n in outputs]
        self.feedthrough = feedthrough

    def output(self, b, u):
        return {"y": u["u"]}


def test_feedthrough_naming_an_input_that_does_not_exist_is_refused_when_added():
    d = Diagram("m")
    with pytest.raises(DiagramError, match=r"^m/blk: feedthrough names \['v'\]") as err:
        d.add(_Declared(feedthrough={"v"}), "blk")
    assert err.value.block_path == "m/blk" and err.value.field == "feedthrough"
    assert "blk" not in d.children


def test_two_ports_of_one_name_are_refused_when_added():
    with pytest.raises(DiagramError, match="two outputs share a name"):
        Diagram("m").add(_Declared(outputs=("y", "y")), "blk")


def test_a_continuous_block_with_a_discrete_sample_time_is_refused_when_added():
    class Cont(Block):
        """dx/dt = u."""

        continuous_states = True

        def __init__(self):
            super().__init__(None, 0.01)
            self.inputs, self.outputs = [Port("u")], [Port("y")]

        def output(self, b, u):
            return {}

        def derivatives(self, b, u):
            pass

    with pytest.raises(DiagramError, match="has continuous states but a discrete"):
        Diagram("m").add(Cont(), "c")


def test_well_formed_declarations_are_added():
    d = Diagram("m")
    d.add(_Declared(feedthrough=set()), "blk")
    assert d.children["blk"].path == "m/blk"
