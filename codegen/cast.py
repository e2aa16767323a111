"""A small C AST, and the printer that renders it as the text of ``generated_c/``.

The C backend builds these nodes (``codegen.cprint``) and renders them once; nothing reads printed
C back. The nodes carry what later steps need as data: a literal its stored value and
:class:`~mbd.types.DataType`, a declaration its type, a comment the block path and requirement IDs
it traces, a function which of its parameters it reads. :class:`Writer` renders functions line by
line and records where each function and each traced comment lands (:class:`Positions`), which
is what traceability reads (``codegen.package.locate_blocks``).

Rendering is exactly the text the string printer wrote before these nodes existed (the committed
``generated_c/`` is byte-for-byte the same): no precedence is inferred. An operand is wrapped in
parentheses only where a node says so: :class:`CParen`, and :class:`CCast`, which parenthesizes an
operand that is not an atom (a name, a member ``p->m`` or a plain literal) unless told otherwise.
"""
from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Union

from mbd.types import DataType

INDENT = "    "


# ===================================================================== expressions
@dataclass(frozen=True)
class CIdent:
    """A name: a local, a parameter, a function (``gain_y``, ``t``, ``mbd_lut_1``)."""

    name: str


@dataclass(frozen=True)
class CMember:
    """``base->member`` (``in->speed``, ``s->pi_xi``, ``cal->kp``)."""

    base: str
    member: str


@dataclass(frozen=True)
class CLiteral:
    """A literal: ``text`` is its C spelling, ``value`` the number it stands for and ``type``, when
    the literal is a stored value of a model type, that type (``(int16_t)-3`` is -3 of sfix16_En4).
    ``ctype`` is the C type the literal was written for (``int64_t`` for ``INT64_C(5)``), or ""."""

    text: str
    value: Any
    type: DataType | None = None
    ctype: str = ""


@dataclass(frozen=True)
class CCast:
    """``(ctype)operand``. ``wrap`` says when the operand is parenthesized: ``"auto"`` unless it
    is an atom, ``"always"``, or ``"never"`` (a call: ``(int16_t)mbd_sat_i32(...)``)."""

    ctype: str
    operand: "CExpr"
    wrap: str = "auto"


@dataclass(frozen=True)
class CParen:
    """``(inner)``."""

    inner: "CExpr"


@dataclass(frozen=True)
class CUnary:
    """``op operand`` without a space (``!x``, ``-x``)."""

    op: str
    operand: "CExpr"


@dataclass(frozen=True)
class CBinary:
    """``left op right`` (spaces around ``op``; operands are not parenthesized)."""

    op: str
    left: "CExpr"
    right: "CExpr"


@dataclass(frozen=True)
class CTernary:
    """``cond ? then : other``."""

    cond: "CExpr"
    then: "CExpr"
    other: "CExpr"


@dataclass(frozen=True)
class CCall:
    """``func(arg, ...)``."""

    func: str
    args: tuple["CExpr", ...] = ()


CExpr = Union[CIdent, CMember, CLiteral, CCast, CParen, CUnary, CBinary, CTernary, CCall]


def is_atom(e: CExpr) -> bool:
    """A name, a member, or a literal spelled with letters, digits and ``_`` only (``12``, ``40000u``,
    ``true``): what a cast may stand in front of without parentheses."""
    if isinstance(e, (CIdent, CMember)):
        return True
    if isinstance(e, CLiteral):
        return e.text.replace("_", "").replace(".", "").isalnum()
    return False


def expr_text(e: CExpr) -> str:
    """The C text of an expression."""
    if isinstance(e, CIdent):
        return e.name
    if isinstance(e, CMember):
        return f"{e.base}->{e.member}"
    if isinstance(e, CLiteral):
        return e.text
    if isinstance(e, CCast):
        inner = expr_text(e.operand)
        wrap = e.wrap == "always" or (e.wrap == "auto" and not is_atom(e.operand))
        return f"({e.ctype})({inner})" if wrap else f"({e.ctype}){inner}"
    if isinstance(e, CParen):
        return f"({expr_text(e.inner)})"
    if isinstance(e, CUnary):
        return f"{e.op}{expr_text(e.operand)}"
    if isinstance(e, CBinary):
        return f"{expr_text(e.left)} {e.op} {expr_text(e.right)}"
    if isinstance(e, CTernary):
        return f"{expr_text(e.cond)} ? {expr_text(e.then)} : {expr_text(e.other)}"
    if isinstance(e, CCall):
        return f"{e.func}({', '.join(expr_text(a) for a in e.args)})"
    raise TypeError(f"not a C expression node: {e!r}")


def children(e: CExpr) -> tuple[CExpr, ...]:
    if isinstance(e, (CCast, CUnary)):
        return (e.operand,)
    if isinstance(e, CParen):
        return (e.inner,)
    if isinstance(e, CBinary):
        return (e.left, e.right)
    if isinstance(e, CTernary):
        return (e.cond, e.then, e.other)
    if isinstance(e, CCall):
        return e.args
    return ()


def walk(e: CExpr) -> Iterator[CExpr]:
    """``e`` and every expression inside it, depth first."""
    yield e
    for c in children(e):
        yield from walk(c)


def substitute(e: CExpr, table: "dict[CExpr, CExpr]") -> CExpr:
    """``e`` with every sub-expression that is a key of ``table`` replaced by its value."""
    if e in table:
        return table[e]
    if isinstance(e, CCast):
        return CCast(e.ctype, substitute(e.operand, table), e.wrap)
    if isinstance(e, CUnary):
        return CUnary(e.op, substitute(e.operand, table))
    if isinstance(e, CParen):
        return CParen(substitute(e.inner, table))
    if isinstance(e, CBinary):
        return CBinary(e.op, substitute(e.left, table), substitute(e.right, table))
    if isinstance(e, CTernary):
        return CTernary(substitute(e.cond, table), substitute(e.then, table), substitute(e.other, table))
    if isinstance(e, CCall):
        return CCall(e.func, tuple(substitute(a, table) for a in e.args))
    return e


class CText(str):
    """C text rendered from a node, carrying the node as ``.node``: what a caller that still
    composes text receives (a literal in an f-string, a table function in a list of definitions)
    without the data of the node being lost to whoever reads it later."""

    node: Any

    def __new__(cls, text: str, node: Any) -> "CText":
        self = super().__new__(cls, text)
        self.node = node
        return self


def node_of(text: Any) -> Any:
    """The node a :class:`CText` was rendered from; None for plain text."""
    return getattr(text, "node", None)


# ===================================================================== statements
@dataclass(frozen=True)
class Trace:
    """What a printed line traces: a block path, the kind of its code there (``"output"``,
    ``"update"``, ``"init"``) and the requirement IDs the line lists."""

    block: str
    kind: str
    requirements: tuple[str, ...] = ()


@dataclass(frozen=True)
class CComment:
    """A whole-line comment ``/* text */``; a block comment of a step carries its :class:`Trace`."""

    text: str
    trace: Trace | None = None


@dataclass(frozen=True)
class CDecl:
    """``[const ]ctype name[ = value];[  /* note */]``; ``type`` is the model type of the value
    (None for a C-only local such as a loop index)."""

    ctype: str
    name: str
    value: CExpr | None = None
    const: bool = True
    type: DataType | None = None
    note: str = ""
    #: the column the note starts after (the statement is padded to ``align`` characters)
    align: int = 0


@dataclass(frozen=True)
class CAssign:
    """``target = value;[  /* note */]``."""

    target: CExpr
    value: CExpr
    note: str = ""
    #: the column the note starts after (the statement is padded to ``align`` characters)
    align: int = 0
    #: what the line traces (a state's initial value traces its block)
    trace: Trace | None = None


@dataclass(frozen=True)
class CExprStmt:
    """``expr;`` (a call for its effect, or a ``(void)`` cast)."""

    expr: CExpr
    note: str = ""
    align: int = 0


@dataclass(frozen=True)
class CIf:
    """``if (cond) {`` then ``} else {`` other ``}``."""

    cond: CExpr
    then: tuple["CStmt", ...]
    other: tuple["CStmt", ...] = ()


@dataclass(frozen=True)
class CLine:
    """One line of a function body written out as text (``depth`` levels below the body), for the
    fixed bodies of lookup-table functions, whose loops and arrays are the same for every table."""

    text: str
    depth: int = 0


CStmt = Union[CComment, CDecl, CAssign, CExprStmt, CIf, CLine]
#: the statement node classes (for isinstance)
CSTMT_TYPES = (CComment, CDecl, CAssign, CExprStmt, CIf, CLine)


def stmt_exprs(s: CStmt) -> tuple[CExpr, ...]:
    """The expressions a statement evaluates or writes."""
    if isinstance(s, CDecl):
        return (s.value,) if s.value is not None else ()
    if isinstance(s, CAssign):
        return (s.target, s.value)
    if isinstance(s, CExprStmt):
        return (s.expr,)
    if isinstance(s, CIf):
        return (s.cond, *[e for st in s.then + s.other for e in stmt_exprs(st)])
    return ()


def stmt_lines(s: CStmt, depth: int = 0) -> list[str]:
    """The lines of one statement at ``depth`` levels of indentation."""
    pad = INDENT * depth
    if isinstance(s, CComment):
        return [f"{pad}/* {s.text} */"]
    if isinstance(s, CDecl):
        head = f"{'const ' if s.const else ''}{s.ctype} {s.name}"
        init = f" = {expr_text(s.value)}" if s.value is not None else ""
        return [f"{pad}{_noted(f'{head}{init};', s.note, s.align)}"]
    if isinstance(s, CAssign):
        return [f"{pad}{_noted(f'{expr_text(s.target)} = {expr_text(s.value)};', s.note, s.align)}"]
    if isinstance(s, CExprStmt):
        return [f"{pad}{_noted(f'{expr_text(s.expr)};', s.note, s.align)}"]
    if isinstance(s, CIf):
        out = [f"{pad}if ({expr_text(s.cond)}) {{"]
        for st in s.then:
            out += stmt_lines(st, depth + 1)
        if s.other:
            out.append(f"{pad}}} else {{")
            for st in s.other:
                out += stmt_lines(st, depth + 1)
        return out + [f"{pad}}}"]
    if isinstance(s, CLine):
        return [INDENT * (depth + s.depth) + s.text if s.text else ""]
    raise TypeError(f"not a C statement node: {s!r}")


def _noted(stmt: str, note: str, align: int) -> str:
    return f"{stmt.ljust(align)}  /* {note} */" if note else stmt


# ===================================================================== functions and struct fields
@dataclass(frozen=True)
class CParam:
    """A parameter ``ctype name`` (``ctype`` includes any ``const`` and ``*``)."""

    ctype: str
    name: str

    @property
    def text(self) -> str:
        sep = "" if self.ctype.endswith("*") else " "
        return f"{self.ctype}{sep}{self.name}"


@dataclass(frozen=True)
class CFunction:
    """A function definition: ``[static ]ret name(params)`` then the body in braces.

    ``wrap_after`` > 0 breaks the parameter list after that many parameters onto a second line
    aligned under the first parameter."""

    ret: str
    name: str
    params: tuple[CParam, ...]
    body: tuple[CStmt, ...]
    static: bool = False
    wrap_after: int = 0

    def signature_lines(self) -> list[str]:
        head = f"{'static ' if self.static else ''}{self.ret} {self.name}("
        texts = [p.text for p in self.params] or ["void"]
        if 0 < self.wrap_after < len(texts):
            first = ", ".join(texts[:self.wrap_after]) + ","
            return [head + first, " " * len(head) + ", ".join(texts[self.wrap_after:]) + ")"]
        return [head + ", ".join(texts) + ")"]

    def reads(self) -> frozenset[str]:
        """The parameters the body uses (as a name or the base of a member), searched in the nodes."""
        names = {p.name for p in self.params}
        used: set[str] = set()
        for st in self.body:
            for e in stmt_exprs(st):
                for n in walk(e):
                    if isinstance(n, CMember) and n.base in names:
                        used.add(n.base)
                    elif isinstance(n, CIdent) and n.name in names:
                        used.add(n.name)
        return frozenset(used)


@dataclass(frozen=True)
class FunctionSpan:
    """A function definition of a generated file: its name, the 1-based line its signature starts
    on, and its body's lines ``body_start`` (the line after the ``{``) up to ``body_end`` (the
    closing ``}``, exclusive)."""

    name: str
    line: int
    body_start: int
    body_end: int


@dataclass(frozen=True)
class TracedLine:
    """Where the writer printed a traced comment: its 1-based line, the function it is in and the
    block, kind and requirement IDs it names."""

    line: int
    function: str
    block: str
    kind: str
    requirements: tuple[str, ...]


@dataclass(frozen=True)
class Region:
    """The lines a block comment introduces: from the comment (``start``) up to ``end``
    (exclusive), where the next comment or the function's closing brace is."""

    block: str
    kind: str
    function: str
    start: int
    end: int


@dataclass
class Positions:
    """What a :class:`Writer` recorded while printing one file."""

    functions: list[FunctionSpan] = field(default_factory=list)
    traced: list[TracedLine] = field(default_factory=list)
    regions: list[Region] = field(default_factory=list)


class Writer:
    """Prints text and functions into one file, counting lines as it goes, and records the span
    of every function and the line of every traced comment (:class:`Positions`)."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.positions = Positions()

    @property
    def line(self) -> int:
        """The 1-based number of the next line to be printed."""
        return len(self.lines) + 1

    def text(self, text: str) -> None:
        """Lines of text as they are (a template's rendering); ``text`` ends in a newline or is empty."""
        if text:
            if not text.endswith("\n"):
                raise ValueError("Writer.text needs whole lines (ending in a newline)")
            self.lines.extend(text[:-1].split("\n"))

    def emit(self, *lines: str) -> None:
        self.lines.extend(lines)

    def function(self, fn: CFunction) -> None:
        """Print ``fn`` and record its span; every statement carrying a :class:`Trace` is recorded
        with its line, and every traced :class:`CComment` (a block comment) with its region."""
        start = self.line
        self.emit(*fn.signature_lines(), "{")
        body_start = self.line
        region: tuple[Trace, int] | None = None   # the block comment whose statements are printing

        def close() -> None:
            if region is not None:
                self.positions.regions.append(Region(region[0].block, region[0].kind, fn.name, region[1], self.line))

        for st in fn.body:
            trace = getattr(st, "trace", None)
            if trace is not None:
                self.positions.traced.append(TracedLine(self.line, fn.name, trace.block, trace.kind,
                                                        trace.requirements))
            if isinstance(st, CComment):
                close()
                region = (trace, self.line) if trace is not None else None
            self.emit(*stmt_lines(st, 1))
        close()
        self.positions.functions.append(FunctionSpan(fn.name, start, body_start, self.line))
        self.emit("}")

    def render(self) -> str:
        return "\n".join(self.lines) + "\n"


def render_function(fn: CFunction) -> str:
    """One function as text (no trailing newline)."""
    w = Writer()
    w.function(fn)
    return "\n".join(w.lines)


def statements_text(stmts: Sequence[CStmt], depth: int = 0) -> list[str]:
    return [ln for s in stmts for ln in stmt_lines(s, depth)]
