"""The grammar of spec files (pyparsing) and the construction of the syntax tree.

Precedence, tightest first (language.md, as in RTAMT): arithmetic (``^`` over unary minus over
``* /`` over ``+ -``); comparison; prefix ``not``, ``always``, ``eventually``, ``at``;
``until``; ``and``; ``or``; ``implies`` (right-associative); ``iff`` and ``xor``. One grammar
covers expressions and formulas; :mod:`stlc.lang.bind` tells them apart and reports misuse.

RTAMT's operators that stlc does not implement (the past-time ones, ``next``, ``rise``,
``fall``, ``unless``) are reserved words: where one is used as an operator the parser stops
with "not supported: ..." (see :data:`UNSUPPORTED`), not with a puzzling syntax error.

After an operator or a declaration keyword the parser does not backtrack (pyparsing's ``-``),
so a syntax error is reported where the text stops making sense, not where the declaration
began.
"""

from __future__ import annotations

import contextvars
import re
import sys
from typing import Any

import pyparsing as pp

from stlc.core import Source, Span, spec_error
from stlc.errors import SpecError
from stlc.lang import ast

#: RTAMT operators stlc rejects, with the reason given (prefix forms, then infix ones).
UNSUPPORTED = {
    "historically": "'historically' (a past-time operator)",
    "once": "'once' (a past-time operator)",
    "prev": "'prev' (the previous sample, a past-time operator)",
    "s_prev": "'s_prev' (the previous sample, a past-time operator)",
    "rise": "'rise' (it compares with the previous sample, a past-time operator)",
    "fall": "'fall' (it compares with the previous sample, a past-time operator)",
    "next": "'next' (the next sample); with sampling period DT write at[DT] phi",
    "s_next": "'s_next' (the next sample); with sampling period DT write at[DT] phi",
    "since": "'since' (a past-time operator)",
    "unless": "'unless' (weak until); write it with until, always and or",
}
_UNSUPPORTED_INFIX = ("since", "unless")
#: RTAMT's one-letter spellings of those operators; not reserved (they are common signal
#: names), but named in the hint of an error next to them.
RTAMT_LETTERS = {"H": "historically", "O": "once", "S": "since", "Y": "prev", "X": "next",
                 "W": "unless", "sX": "s_next", "sY": "s_prev"}  # fmt: skip
#: RTAMT's file structure that stlc does not take, by the word an error finds.
_RTAMT_FILE = {
    "specification": "RTAMT's 'specification NAME' header is not supported; leave it out",
    "from": "RTAMT's imports are not supported",
    "import": "RTAMT's imports are not supported",
    "@": "RTAMT's annotations (@topic) are not supported",
}

#: Words that cannot name a signal, param, let or spec.
RESERVED = (
    "signal", "param", "let", "spec", "include", "int", "real", "in", "true", "false",
    "TRUE", "FALSE", "and", "or", "not", "implies", "iff", "xor", "always", "eventually",
    "until", "at", "inf", "G", "F", "U", *UNSUPPORTED,
)  # fmt: skip

_source: contextvars.ContextVar[Source] = contextvars.ContextVar("stlc_source")


def _span(s: str, loc: int) -> Span:
    # Some composite elements report where they started, before the whitespace they skip.
    while loc < len(s) and s[loc] in " \t\r\n":
        loc += 1
    return Span(_source.get(), pp.lineno(loc, s), pp.col(loc, s))


class _Tok:
    """A token that remembers where it was (operators, identifiers)."""

    __slots__ = ("loc", "text")

    def __init__(self, text: str, loc: int) -> None:
        self.text, self.loc = text, loc


def _tok(canonical: str | None = None):
    def action(s: str, loc: int, toks: pp.ParseResults) -> _Tok:
        return _Tok(canonical or toks[0], loc)

    return action


def _op(canonical: str, *spellings: str) -> pp.ParserElement:
    """An operator token with several spellings; keywords need a word boundary."""
    alts = []
    for sp in spellings:
        if re.fullmatch(r"[A-Za-z_]\w*", sp):
            alts.append(pp.Keyword(sp))
        else:
            alts.append(pp.Regex(sp))
    el = pp.MatchFirst(alts).set_name(f"'{spellings[0]}'")
    return el.set_parse_action(_tok(canonical))


def _unsupported(s: str, loc: int, toks: pp.ParseResults) -> None:
    raise spec_error(f"not supported: {UNSUPPORTED[toks[0]]}", _span(s, loc))


def _build() -> tuple[pp.ParserElement, pp.ParserElement]:
    LPAR, RPAR = pp.Suppress("("), pp.Suppress(")").set_name("')'")
    LBRACK, RBRACK = pp.Suppress("["), pp.Suppress("]").set_name("']'")

    reserved = pp.MatchFirst([pp.Keyword(w) for w in RESERVED])
    ident = (~reserved + pp.Regex(r"[A-Za-z_][A-Za-z0-9_]*").set_name("name")).set_name("name")
    ident.set_parse_action(_tok())

    number = pp.Regex(r"(?:\d+(?:\.\d+)?|\.\d+)(?:[eE][+-]?\d+)?")
    number.set_name("number").set_parse_action(
        lambda s, loc, t: ast.Number(_span(s, loc), float(t[0]))
    )

    AND = _op("and", "and", "&&", "&", "∧")
    OR = _op("or", "or", r"\|\|", r"\|", "∨")
    NOT = _op("not", "not", r"!(?!=)", "¬")
    IMPLIES = _op("implies", "implies", "->", "→")
    IFF = _op("iff", "iff", "<->", "↔")
    XOR = _op("xor", "xor")
    ALWAYS = _op("always", "always", "G", "□")
    EVENTUALLY = _op("eventually", "eventually", "F", "◇")
    UNTIL = _op("until", "until", "U")
    AT = _op("at", "at")
    TRUE = (pp.Keyword("true") | pp.Keyword("TRUE")).set_parse_action(lambda: "true")
    FALSE = (pp.Keyword("false") | pp.Keyword("FALSE")).set_parse_action(lambda: "false")
    IN = pp.Suppress(pp.Keyword("in")).set_name("'in'")
    CMP = pp.Regex(r">=|<=|==|!==|!=|≥|≤|≠|>|<(?!->)").set_name("comparison")
    CMP.set_parse_action(
        lambda s, loc, t: _Tok({"≥": ">=", "≤": "<=", "≠": "!=", "!==": "!="}.get(t[0], t[0]),
                               loc)
    )  # fmt: skip
    UNSUPPORTED_PREFIX = pp.MatchFirst(
        [pp.Keyword(w) for w in UNSUPPORTED if w not in _UNSUPPORTED_INFIX]
    ).set_parse_action(_unsupported)
    UNSUPPORTED_INFIX = pp.MatchFirst([pp.Keyword(w) for w in _UNSUPPORTED_INFIX])
    UNSUPPORTED_INFIX.set_parse_action(_unsupported)
    PLUS, MINUS = pp.Regex(r"\+"), pp.Regex(r"-(?!>)")
    TIMES, DIVIDE = pp.Regex(r"\*(?!\*)"), pp.Regex("/")
    POW = pp.Regex(r"\^|\*\*")
    for el in (PLUS, MINUS, TIMES, DIVIDE, POW):
        el.set_parse_action(_tok())
    MINUS.set_name("expression")  # it is the first thing tried where an operand is expected
    UNIT = pp.Regex(r"(?:ms|us|ns|s)(?![A-Za-z0-9_])").set_name("unit")

    top = pp.Forward().set_name("formula")
    arith = pp.Forward().set_name("expression")
    unary = pp.Forward().set_name("expression")
    prefix = pp.Forward().set_name("formula")
    implies = pp.Forward().set_name("formula")

    # -- atoms
    call = ident + LPAR + pp.Group(pp.Opt(pp.DelimitedList(top))) - RPAR
    call.set_parse_action(
        lambda s, loc, t: ast.Call(_span(s, loc), t[0].text, tuple(t[1]))
    )
    index = ident + LBRACK - top - RBRACK
    index.set_parse_action(lambda s, loc, t: ast.Index(_span(s, loc), t[0].text, t[1]))
    name = ident.copy().add_parse_action(lambda s, loc, t: ast.Name(_span(s, loc), t[0].text))
    boolean = (TRUE | FALSE).set_parse_action(
        lambda s, loc, t: ast.Bool(_span(s, loc), t[0] == "true")
    )
    comp_op = (AND | OR).set_name("'and' or 'or'")
    comprehension = (
        comp_op + ident + IN - arith - pp.Suppress("..").set_name("'..'") - arith
        - pp.Suppress(":").set_name("':'") - top
    )
    comprehension.set_parse_action(
        lambda s, loc, t: ast.Comprehension(
            _span(s, loc), t[0].text, t[1].text, t[2], t[3], t[4]
        )
    )
    paren = LPAR - top - RPAR
    atom = (number | boolean | comprehension | call | index | name | paren).set_name(
        "expression or formula"
    )

    # -- arithmetic
    power = atom + pp.Opt(POW - unary)
    power.set_parse_action(_binary_chain)
    negative = (MINUS - unary).set_parse_action(lambda s, loc, t: ast.Neg(_span(s, loc), t[1]))
    unary <<= (negative | (pp.Suppress("+") - unary) | power).set_name("expression")
    product = (unary + pp.ZeroOrMore((TIMES | DIVIDE) - unary)).set_parse_action(_binary_chain)
    arith <<= (product + pp.ZeroOrMore((PLUS | MINUS) - product)).set_parse_action(
        _binary_chain
    )
    compare = (arith + pp.ZeroOrMore(CMP - arith)).set_parse_action(_compare_chain)

    # -- intervals
    bound = (arith + pp.Opt(UNIT)).set_name("bound")
    bound.set_parse_action(
        lambda s, loc, t: ast.Bound(_span(s, loc), t[0], t[1] if len(t) > 1 else None)
    )
    infinity = pp.Keyword("inf").set_parse_action(lambda s, loc, t: ast.Bound(_span(s, loc),
                                                                              None, None))
    bound_or_inf = (bound | infinity).set_name("bound")
    interval = (LBRACK - bound_or_inf - pp.Suppress(pp.one_of(", :")).set_name("',' or ':'")
                - bound_or_inf)  # fmt: skip
    interval = (interval - RBRACK).set_name("interval")
    interval.set_parse_action(lambda s, loc, t: ast.Interval(_span(s, loc), t[0], t[1]))
    opt_interval = interval | pp.Empty().set_parse_action(lambda: _NO_INTERVAL)

    # -- formulas
    temporal = (ALWAYS | EVENTUALLY) - opt_interval - prefix
    temporal.set_parse_action(
        lambda s, loc, t: ast.Temporal(_span(s, loc), t[0].text, _interval(t[1]), t[2])
    )
    at = AT - LBRACK - bound_or_inf - RBRACK - prefix
    at.set_parse_action(lambda s, loc, t: ast.At(_span(s, loc), t[1], t[2]))
    negation = (NOT - prefix).set_parse_action(lambda s, loc, t: ast.NotF(_span(s, loc), t[1]))
    prefix <<= (negation | temporal | at | UNSUPPORTED_PREFIX | compare).set_name("formula")
    until = (prefix + pp.ZeroOrMore((UNTIL | UNSUPPORTED_INFIX) - opt_interval - prefix))
    until.set_parse_action(_until_chain)
    conj = (until + pp.ZeroOrMore(AND - until)).set_parse_action(_logic_chain)
    disj = (conj + pp.ZeroOrMore(OR - conj)).set_parse_action(_logic_chain)
    implies <<= (disj + pp.Opt(IMPLIES - implies)).set_parse_action(_implies)
    top <<= (implies + pp.ZeroOrMore((IFF | XOR) - implies)).set_parse_action(_iff_chain)

    # -- declarations
    def kw(word: str) -> pp.ParserElement:
        return pp.Keyword(word).set_parse_action(_tok())

    DEFINE = pp.Suppress(":=").set_name("':='")
    signal_decl = kw("signal") - pp.DelimitedList(ident)
    signal_decl.set_parse_action(
        lambda s, loc, t: ast.SignalDecl(_span(s, loc), tuple((i.text, _span(s, i.loc))
                                                             for i in t[1:]))
    )
    array_lit = pp.Group(LBRACK + pp.Opt(pp.DelimitedList(arith)) - RBRACK)
    array_param = pp.Literal("[") - pp.Suppress("]") - pp.Opt(pp.Suppress("=") - array_lit)
    typed_param = (
        pp.Literal(":") - (pp.Keyword("int") | pp.Keyword("real")).set_name("'int' or 'real'")
        - pp.Opt(pp.Suppress("=") - arith)
    )
    plain_param = pp.Opt(pp.Suppress("=") - arith)
    param_decl = kw("param") - ident - (array_param | typed_param | plain_param)
    param_decl.set_parse_action(_param_decl)
    let_decl = kw("let") - ident - DEFINE - top
    let_decl.set_parse_action(lambda s, loc, t: ast.LetDecl(_span(s, loc), t[1].text, t[2]))
    template_params = pp.Group(LPAR - pp.DelimitedList(ident) - RPAR)
    spec_decl = kw("spec") - ident - pp.Opt(template_params) - DEFINE - top
    spec_decl.set_parse_action(_spec_decl)
    include_decl = kw("include") - pp.QuotedString('"', esc_char="\\").set_name("file name")
    include_decl.set_parse_action(lambda s, loc, t: ast.IncludeDecl(_span(s, loc), t[1]))
    # RTAMT's declarations: [input|output] float x (a signal), const float c = 3 (a param)
    domain = pp.MatchFirst([pp.Keyword(w) for w in ("float", "int", "long", "real", "complex")])
    domain = domain.set_name("a type (float, int, long or real)").set_parse_action(_tok())
    io_type = (pp.Keyword("input") | pp.Keyword("output")).suppress()
    variable_decl = (io_type - domain | domain) - ident - pp.Opt(pp.Literal("=") - arith)
    variable_decl.set_parse_action(_variable_decl)
    const_decl = kw("const") - domain - ident - pp.Suppress("=").set_name("'='") - arith
    const_decl.set_parse_action(_const_decl)
    what = "a declaration (signal, param, let, spec or include)"
    decl = (signal_decl | param_decl | let_decl | spec_decl | include_decl | variable_decl
            | const_decl).set_name(what)  # fmt: skip
    module = pp.ZeroOrMore(decl + pp.Opt(pp.Suppress(";"))) + pp.StringEnd().set_name(what)
    return module, top + pp.StringEnd().set_name("the end of the formula")


_NO_INTERVAL = _Tok("", -1)


def _interval(tok: Any) -> ast.Interval | None:
    return None if tok is _NO_INTERVAL else tok


def _binary_chain(s: str, loc: int, t: pp.ParseResults) -> Any:
    """Left-associative ``a op b op c``; ``^`` (a single optional tail) is right-associative
    because its right operand is parsed recursively."""
    out = t[0]
    for i in range(1, len(t), 2):
        op = t[i]
        out = ast.Arith(_span(s, op.loc), op.text.replace("**", "^"), out, t[i + 1])
    return out


def _compare_chain(s: str, loc: int, t: pp.ParseResults) -> Any:
    if len(t) == 1:
        return t[0]
    ops = tuple(t[i].text for i in range(1, len(t), 2))
    return ast.Compare(_span(s, t[1].loc), ops, tuple(t[0::2]))


def _until_chain(s: str, loc: int, t: pp.ParseResults) -> Any:
    out = t[0]
    for i in range(1, len(t), 3):
        out = ast.UntilF(_span(s, t[i].loc), _interval(t[i + 1]), out, t[i + 2])
    return out


def _logic_chain(s: str, loc: int, t: pp.ParseResults) -> Any:
    if len(t) == 1:
        return t[0]
    return ast.Logic(_span(s, t[1].loc), t[1].text, tuple(t[0::2]))


def _implies(s: str, loc: int, t: pp.ParseResults) -> Any:
    if len(t) == 1:
        return t[0]
    return ast.Implies(_span(s, t[1].loc), t[0], t[2])


def _iff_chain(s: str, loc: int, t: pp.ParseResults) -> Any:
    out = t[0]
    for i in range(1, len(t), 2):
        kind = ast.IffF if t[i].text == "iff" else ast.XorF
        out = kind(_span(s, t[i].loc), out, t[i + 1])
    return out


def _param_decl(s: str, loc: int, t: pp.ParseResults) -> ast.ParamDecl:
    name = t[1].text
    rest = list(t[2:])
    kind, default = "real", None
    if rest and rest[0] == "[":
        kind = "array"
        default = tuple(rest[1]) if len(rest) > 1 else None
    elif rest and rest[0] == ":":
        kind = rest[1]
        default = rest[2] if len(rest) > 2 else None
    elif rest:
        default = rest[0]
    return ast.ParamDecl(_span(s, loc), name, kind, default)


def _real_type(s: str, tok: _Tok) -> None:
    if tok.text == "complex":
        raise spec_error("not supported: complex signals (robustness is defined for real ones)",
                         _span(s, tok.loc))  # fmt: skip


def _variable_decl(s: str, loc: int, t: pp.ParseResults) -> ast.SignalDecl:
    """RTAMT's ``[input|output] float x``: a signal."""
    _real_type(s, t[0])
    if len(t) > 2:
        raise spec_error("not supported: a variable with a value; write let NAME := EXPR",
                         _span(s, t[2].loc if isinstance(t[2], _Tok) else loc))
    return ast.SignalDecl(_span(s, loc), ((t[1].text, _span(s, t[1].loc)),))


def _const_decl(s: str, loc: int, t: pp.ParseResults) -> ast.ParamDecl:
    """RTAMT's ``const float c = 3``: a parameter with a default."""
    _real_type(s, t[1])
    kind = "int" if t[1].text in ("int", "long") else "real"
    return ast.ParamDecl(_span(s, loc), t[2].text, kind, t[3])


def _spec_decl(s: str, loc: int, t: pp.ParseResults) -> ast.SpecDecl:
    name = t[1].text
    if len(t) == 4:
        return ast.SpecDecl(_span(s, loc), name, tuple(p.text for p in t[2]), t[3])
    return ast.SpecDecl(_span(s, loc), name, None, t[2])


_MODULE, _FORMULA = _build()

#: Deepest nesting the parser accepts (pyparsing recurses ~15 frames per level).
MAX_DEPTH = 200


def _found(text: str, loc: int) -> str:
    m = re.match(r"\s*(\w+|\S)", text[loc:])
    return f"'{m.group(1)}'" if m else "end of file"


_COMMENT = re.compile(r'"(?:[^"\\\n]|\\.)*"|#[^\n]*|//[^\n]*|/\*.*?(?:\*/|\Z)', re.DOTALL)


def _blank_comments(text: str) -> str:
    """Comments (``# ...``, and RTAMT's ``// ...`` and ``/* ... */``) replaced by spaces, lines
    and columns kept; much faster than pyparsing's ignore."""

    def blank(m: re.Match[str]) -> str:
        text = m.group(0)
        return text if text[0] == '"' else re.sub(r"[^\n]", " ", text)

    return _COMMENT.sub(blank, text)


def _syntax_message(err: pp.ParseBaseException, text: str) -> str:
    found = _found(text, err.loc)
    word = found.strip("'")
    if "unwanted token" in err.msg and word in RESERVED:
        return f"'{word}' is a reserved word; it cannot be used as a name"
    expected = err.msg[len("Expected "):] if err.msg.startswith("Expected ") else err.msg
    expected = re.sub(r", found .*", "", expected)
    message = f"syntax error: expected {expected}, found {found}"
    if expected.startswith("a declaration"):
        if word in _RTAMT_FILE:
            return f"{message} ({_RTAMT_FILE[word]})"
        if re.match(r"\s*\w+\s*=[^=]", text[err.loc:]):
            return (f"{message} (an RTAMT assertion 'NAME = phi' is written 'spec NAME := phi' "
                    "here)")  # fmt: skip
    # RTAMT's one-letter operators are names here: say so when one is at or before the error
    before = re.search(r"(\w+)\s*(?:\[[^\]]*\]?)?\s*$", text[: err.loc])
    for w in (word, before.group(1) if before else ""):
        if w in RTAMT_LETTERS:
            return f"{message} (RTAMT's '{w}' is '{RTAMT_LETTERS[w]}', which stlc does not " \
                   "support; here it is a name)"
    return message


def _parse(element: pp.ParserElement, text: str, filename: str) -> tuple[Source, Any]:
    """The source (the one object every span refers to) and the parse results."""
    source = Source(filename, text)
    token = _source.set(source)
    old_limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(old_limit, 20 * MAX_DEPTH * 15))
    try:
        return source, element.parse_string(_blank_comments(text), parse_all=True)
    except pp.ParseBaseException as err:
        loc = err.loc + len(re.match(r"\s*", text[err.loc:]).group(0))  # at the token found
        line = pp.lineno(loc, text)
        raise SpecError(_syntax_message(err, text), filename, line, pp.col(loc, text),
                        source.line(line)) from None  # fmt: skip
    except RecursionError:
        raise SpecError(
            f"the spec is nested too deeply (more than about {MAX_DEPTH} levels)",
            filename, 1, 1, source.line(1),
        ) from None
    finally:
        sys.setrecursionlimit(old_limit)
        _source.reset(token)


def parse_module(text: str, filename: str = "<string>") -> ast.Module:
    """Parse one spec file into its syntax tree, or raise a located :class:`SpecError`."""
    source, decls = _parse(_MODULE, text, filename)
    return ast.Module(source, tuple(decls))


def parse_term(text: str, filename: str = "<formula>") -> tuple[Source, ast.Term]:
    """Parse one formula (as RTAMT takes it, e.g. ``always[0:5](x >= 3)``) into its syntax
    tree, or raise a located :class:`SpecError`."""
    source, (term,) = _parse(_FORMULA, text, filename)
    return source, term
