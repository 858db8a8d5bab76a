"""Build interconnections from mu-Tools style strings (``sysic``).

In MATLAB mu-Tools (thesis Appendix A) a generalized plant is described by a
few strings: the external inputs (``inputvar``), the outputs (``outputvar``)
and, for every subsystem, what is fed into it (``input_to_<name>``).
``sysic`` then writes the loop equations and returns one state-space model.
This module does the same in Python, with the very strings of the thesis::

    P = sysic({'Process': G, 'Wa': Wa, 'Wc': Wc, 'Wd': Wd,
               'Wu': Wu, 'Wf': Wf, 'Wn': Wn},
              inputvar='[pertin{1} ; f{1} ; n{2}; r{1}; a{1} ; u{1}]',
              outputvar='[Wu ; Wc ; Wd ; Wa ; r ;Process + Wn]',
              input_to={'Process': '[u +Wf + pertin ]', 'Wf': '[ f ]',
                        'Wn': '[ n ]', 'Wu': '[ u ]',
                        'Wc': '[Process(1);Process(2)-r]',
                        'Wa': '[ a ]', 'Wd': '[ a-Wf ]'})

The module has three parts, each small enough to read on its own:

1. a tokenizer that cuts a string into names, numbers and punctuation;
2. a recursive-descent parser with one method per rule of the grammar
   below, which turns the tokens into channels and terms;
3. the algebra: every channel becomes a row block of a routing matrix, and
   the loop equations are solved once, exactly, for the state-space matrices.

Grammar of the strings (``[...]`` around the whole list may be omitted)::

    inputvar    :=  '[' declaration { ';' declaration } ']'
    declaration :=  NAME [ '{' INTEGER '}' ]            e.g.  n{2}   r
    signals     :=  '[' channel { ';' channel } ']'      (outputvar, input_to)
    channel     :=  [ '+' | '-' ] term { ( '+' | '-' ) term }
    term        :=  [ NUMBER '*' ] NAME [ selection ]    e.g.  2*r  Process(1)
    selection   :=  '(' [ '[' ] item { [ ',' ] item } [ ']' ] ')'
    item        :=  INTEGER [ ':' INTEGER [ ':' INTEGER ] ]

Channel indices in a selection are 1-based and ranges include both ends, as
in MATLAB: ``Process(2:3)``, ``Process([1 3])``, ``n(2)``. Numeric
coefficients (``2*r``) are an extension of mu-Tools.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Mapping
from dataclasses import dataclass
from decimal import Decimal
from fractions import Fraction

import numpy as np
import control
import scipy.sparse
import scipy.sparse.csgraph

from ._validate import (WellPosednessError, as_statespace, check_well_posed,
                        describe, indexed_labels, unique_labels)

__all__ = [
    "sysic",
    "SysicError",
    "SysicSyntaxError",
    "SysicNameError",
    "SysicWidthError",
    "ChannelIndexError",
    "AlgebraicLoopError",
]


# ---------------------------------------------------------------------------
# Errors
# ---------------------------------------------------------------------------

class SysicError(ValueError):
    """Base class of every error raised by :func:`sysic` for a bad description."""


class SysicSyntaxError(SysicError):
    """A string could not be parsed; ``position`` is the 0-based offset."""

    def __init__(self, message: str, text: str = "", position: int | None = None):
        super().__init__(message)
        self.text = text
        self.position = position


class SysicNameError(SysicError, KeyError):
    """An unknown, missing, duplicated or clashing name."""

    # KeyError would print the message in quotes; show it as plain text.
    __str__ = ValueError.__str__


class SysicWidthError(SysicError):
    """Signals of different widths added, or a wrong number of inputs."""


class ChannelIndexError(SysicWidthError, IndexError):
    """A channel selection such as ``Process(3)`` is out of range."""


class AlgebraicLoopError(SysicError, WellPosednessError):
    """The direct feedthrough (D matrices) forms a loop that is not well posed.

    Also a :class:`fourdof_edu.WellPosednessError`: the package's one
    well-posedness test (:func:`fourdof_edu._validate.check_well_posed`)
    found it.

    ``subsystems`` lists the names of the subsystems in the loop.
    """

    def __init__(self, message: str, subsystems: tuple[str, ...] = ()):
        super().__init__(message)
        self.subsystems = subsystems


# ---------------------------------------------------------------------------
# 1. Tokenizer
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class _Token:
    kind: str      # 'name', 'number', one of the punctuation characters, or 'end'
    text: str
    pos: int       # 0-based offset of the first character in the string


_TOKEN_RE = re.compile(r"""
      (?P<space>\s+)
    | (?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)
    | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
    | (?P<punct>[\[\](){};,:+\-*])
""", re.VERBOSE)


def _pointer(text: str, pos: int) -> str:
    """The string with a caret under position ``pos``, for error messages."""
    return f"\n    {text}\n    {' ' * pos}^"


def _tokenize(text: str, what: str) -> list[_Token]:
    tokens = []
    pos = 0
    while pos < len(text):
        match = _TOKEN_RE.match(text, pos)
        if match is None:
            raise SysicSyntaxError(
                f"{what}: unexpected character {text[pos]!r} at position {pos}; "
                "only names, numbers, [ ] ( ) { } ; , : + - * are allowed:"
                + _pointer(text, pos), text, pos)
        kind = match.lastgroup
        if kind != "space":
            tokens.append(_Token(match.group() if kind == "punct" else kind,
                                 match.group(), pos))
        pos = match.end()
    tokens.append(_Token("end", "", len(text)))
    return tokens


# ---------------------------------------------------------------------------
# 2. Parser
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class _Declaration:
    """One external input of ``inputvar``: a name and its width."""
    name: str
    width: int
    pos: int


@dataclass(frozen=True)
class _Term:
    """``coef * name(selection)``; ``selection`` holds 1-based indices or None."""
    coef: float
    coef_text: str  # |coef| as an exact fraction, e.g. '1/2': labels may not hold '.'
    name: str
    selection: tuple[int, ...] | None
    selection_text: str
    pos: int

    def label(self) -> str:
        return self.name + (f"({self.selection_text})" if self.selection is not None else "")


@dataclass(frozen=True)
class _Channel:
    """A sum of terms: one entry of ``outputvar`` or of an ``input_to`` string."""
    terms: tuple[_Term, ...]
    number: int    # 1-based position in its list, for error messages
    pos: int

    def label(self) -> str:
        """Canonical text, e.g. ``'Process(2) - r'``, used to name outputs."""
        parts = []
        for k, term in enumerate(self.terms):
            magnitude = abs(term.coef)
            factor = "" if magnitude == 1 else f"{term.coef_text}*"
            if k == 0:
                parts.append(("-" if term.coef < 0 else "") + factor + term.label())
            else:
                parts.append(("- " if term.coef < 0 else "+ ") + factor + term.label())
        return " ".join(parts)


def _coefficient_label(text: str) -> str:
    """A coefficient written exactly and without '.', which python-control
    does not allow in signal names: '0.5' -> '1/2', '2.5e-17' -> '25e-18'."""
    fraction = str(Fraction(text))
    if len(fraction) <= 10:
        return fraction
    _, digits, exponent = Decimal(text).normalize().as_tuple()
    return "".join(map(str, digits)) + f"e{exponent}"


class _Parser:
    """Recursive-descent parser: one method per rule of the module's grammar."""

    def __init__(self, text: str, what: str):
        self.text = text
        self.what = what
        self.tokens = _tokenize(text, what)
        self.i = 0

    # -- helpers ----------------------------------------------------------
    def peek(self) -> _Token:
        return self.tokens[self.i]

    def take(self) -> _Token:
        token = self.tokens[self.i]
        self.i += 1
        return token

    def error(self, message: str, token: _Token | None = None, *,
              found: bool = True) -> SysicSyntaxError:
        """A syntax error at ``token`` (default: the next one), with a caret."""
        token = token or self.peek()
        if found:
            seen = "the end of the string" if token.kind == "end" else repr(token.text)
            message += f", but found {seen}"
        return SysicSyntaxError(
            f"{self.what}: {message} at position {token.pos}:"
            + _pointer(self.text, token.pos), self.text, token.pos)

    def expect(self, kind: str, message: str) -> _Token:
        if self.peek().kind != kind:
            raise self.error(message)
        return self.take()

    def integer(self, message: str) -> int:
        token = self.expect("number", message)
        if not re.fullmatch(r"\d+", token.text):
            raise self.error(message, token)
        return int(token.text)

    # -- the list rule, shared by all three kinds of string -------------------
    def semicolon_list(self, item):
        """``'[' item { ';' item } ']'``; the brackets may be left out.

        An empty list ``'[]'`` returns ``[]``: the caller decides whether
        that is allowed.
        """
        bracketed = self.peek().kind == "["
        if bracketed:
            self.take()
            if self.peek().kind == "]":
                self.take()
                self.expect("end", "expected nothing after the closing ']'")
                return []
        items = [item(1)]
        while self.peek().kind == ";":
            self.take()
            items.append(item(len(items) + 1))
        if self.peek().kind == ",":
            raise self.error("entries are separated by ';', not ','", found=False)
        if bracketed:
            self.expect("]", "expected ';' between entries or ']' to close the list")
        self.expect("end", "expected ';' between entries"
                    if not bracketed else "expected nothing after the closing ']'")
        return items

    # -- inputvar -----------------------------------------------------------
    def declaration(self, number: int) -> _Declaration:
        name = self.expect("name", "expected the name of an input, such as n{2} or r")
        width = 1
        if self.peek().kind == "{":
            self.take()
            width = self.integer("expected a positive integer width inside { }, as in n{2}")
            if width < 1:
                raise self.error("an input needs a width of at least 1",
                                 self.tokens[self.i - 1], found=False)
            self.expect("}", "expected '}' after the width")
        elif self.peek().kind == "(":
            raise self.error("the width of an input is written in curly braces, "
                             f"as in {name.text}{{2}}, not in parentheses",
                             found=False)
        return _Declaration(name.text, width, name.pos)

    # -- outputvar and input_to -------------------------------------------------
    def channel(self, number: int) -> _Channel:
        start = self.peek()
        sign = 1.0
        if self.peek().kind in ("+", "-"):
            sign = -1.0 if self.take().kind == "-" else 1.0
        terms = [self.term(sign)]
        while self.peek().kind in ("+", "-"):
            sign = -1.0 if self.take().kind == "-" else 1.0
            terms.append(self.term(sign))
        if self.peek().kind == ",":
            raise self.error("entries are separated by ';' (a ',' belongs inside a "
                             "selection such as Process(1,3))", found=False)
        if self.peek().kind not in (";", "]", "end"):
            raise self.error("expected '+', '-', ';' or ']' after a signal")
        return _Channel(tuple(terms), number, start.pos)

    def term(self, sign: float) -> _Term:
        coef, coef_text = sign, "1"
        if self.peek().kind == "number":
            number = self.take()
            if self.peek().kind != "*":
                raise self.error(f"a number must multiply a signal, as in "
                                 f"{number.text}*r; expected '*' after {number.text}")
            self.take()
            coef = sign * float(number.text)
            if not np.isfinite(coef):
                # float('1e999') is inf: caught here, or it surfaces much
                # later as a non-finite D matrix that looks like a bad loop
                raise self.error(f"the coefficient {number.text} is not finite "
                                 "(it overflows a float); write a finite number",
                                 number, found=False)
            coef_text = _coefficient_label(number.text)
        name = self.expect("name", "expected a signal name (a subsystem or an input)")
        selection, selection_text = None, ""
        if self.peek().kind == "(":
            selection, selection_text = self.selection()
        return _Term(coef, coef_text, name.text, selection, selection_text, name.pos)

    def selection(self) -> tuple[tuple[int, ...], str]:
        """``(2)``, ``(2:3)``, ``([1 3])``, ``(1,3)``: 1-based channel numbers."""
        opening = self.take()   # '('
        bracketed = self.peek().kind == "["
        if bracketed:
            self.take()
        indices: list[int] = []
        while self.peek().kind == "number":
            indices.extend(self.item())
            if self.peek().kind == ",":
                self.take()
        if not indices:
            raise self.error("expected channel numbers inside ( ), as in Process(1) "
                             "or Process(2:3)")
        if bracketed:
            self.expect("]", "expected ']' to close the list of channel numbers")
        closing = self.expect(")", "expected ')' to close the channel selection")
        text = " ".join(self.text[opening.pos + 1:closing.pos].split())
        return tuple(indices), text

    def item(self) -> list[int]:
        """``a``, ``a:b`` or ``a:step:b`` (MATLAB order), both ends included."""
        first = self.peek()
        parts = [self.integer("expected a whole channel number (1, 2, ...)")]
        while self.peek().kind == ":" and len(parts) < 3:
            self.take()
            parts.append(self.integer("expected a whole channel number after ':'"))
        if len(parts) == 1:
            return parts
        start, step, stop = (parts[0], 1, parts[1]) if len(parts) == 2 else parts
        if step == 0:
            raise self.error("a range a:step:b needs a nonzero step", first, found=False)
        values = list(range(start, stop + 1, step))   # integer() made step >= 0
        if not values:
            raise self.error(f"the range {':'.join(map(str, parts))} selects no channel",
                             first, found=False)
        return values


def _parse(text, what: str, rule: str) -> list:
    if not isinstance(text, str):
        raise TypeError(f"Parameter {what} should be a string such as "
                        f"'[r; Process]', but got {describe(text)}.")
    if not text.strip():
        raise SysicError(f"Parameter {what} is an empty string; write the list of "
                         "signals in square brackets, e.g. '[r; Process(1) - r]'.")
    parser = _Parser(text, what)
    return parser.semicolon_list(getattr(parser, rule))


# ---------------------------------------------------------------------------
# 3. From parsed channels to matrices
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class _Source:
    """A named signal vector: columns ``offset .. offset+width-1`` of [y; w]."""
    offset: int
    width: int
    kind: str      # 'subsystem' (its outputs) or 'input' (external)


def _unknown_name(name: str, sources: Mapping[str, _Source], what: str,
                  text: str, pos: int) -> SysicNameError:
    close = difflib.get_close_matches(name, list(sources), n=3, cutoff=0.6)
    hint = f" Did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
    subs = ", ".join(n for n, s in sources.items() if s.kind == "subsystem") or "none"
    ins = ", ".join(n for n, s in sources.items() if s.kind == "input") or "none"
    return SysicNameError(
        f"{what}: unknown signal {name!r} at position {pos}; it is neither a "
        f"subsystem nor an external input.{hint} Subsystems: {subs}; "
        f"inputs: {ins}." + _pointer(text, pos))


def _channel_rows(channel: _Channel, sources: Mapping[str, _Source], ncols: int,
                  what: str, text: str) -> np.ndarray:
    """The rows of the routing matrix that produce one channel from [y; w]."""
    widths = []
    picks = []
    for term in channel.terms:
        if term.name not in sources:
            raise _unknown_name(term.name, sources, what, text, term.pos)
        src = sources[term.name]
        noun = "outputs" if src.kind == "subsystem" else "channels"
        if term.selection is None:
            index = np.arange(src.width)
        else:
            bad = [k for k in term.selection if not 1 <= k <= src.width]
            if bad:
                raise ChannelIndexError(
                    f"{what}: {term.label()} selects channel {bad[0]}, but "
                    f"{term.name} has {src.width} {noun} (width {src.width}); "
                    f"channel numbers run from 1 to {src.width} (1-based, as in "
                    "MATLAB)." + _pointer(text, term.pos))
            index = np.asarray(term.selection) - 1
        widths.append(index.size)
        picks.append((term.coef, src.offset + index))
    if len(set(widths)) > 1:
        # Show the sum with the width of every term, e.g.
        # "Process (width 2) + r (width 1)".
        narrow = min(widths)
        wide = channel.terms[widths.index(max(widths))].name
        example = f"{wide}({1 if narrow == 1 else f'1:{narrow}'})"
        shown = []
        for k, (term, width) in enumerate(zip(channel.terms, widths)):
            sign = ("-" if term.coef < 0 else "") if k == 0 else ("- " if term.coef < 0 else "+ ")
            shown.append(f"{sign}{term.label()} (width {width})")
        raise SysicWidthError(
            f"{what}: channel {channel.number} '{channel.label()}' adds signals of "
            f"different widths: {' '.join(shown)}. Every term of a sum must have "
            f"the same width; select channels, e.g. {example}."
            + _pointer(text, channel.pos))
    rows = np.zeros((widths[0], ncols))
    for coef, columns in picks:
        rows[np.arange(widths[0]), columns] += coef
    return rows


def _check_name(name, what: str) -> str:
    if not isinstance(name, str):
        raise TypeError(f"{what}: names must be strings, but got {describe(name)}.")
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise SysicError(
            f"{what}: {name!r} is not a valid signal name; use letters, digits and "
            "underscores, starting with a letter (as MATLAB does).")
    return name


def _check_loops(DL: np.ndarray, owner: list[str]) -> None:
    """Raise AlgebraicLoopError if I - D L is (numerically) singular.

    The nonzero pattern of D L is a directed graph on the subsystem outputs
    (an edge means "feeds through a D matrix into"). Ordering its strongly
    connected components makes I - D L block triangular, so it is singular
    exactly when one diagonal block is: checking the blocks one by one tells
    which subsystems form the offending loop.
    """
    n = DL.shape[0]
    if n == 0 or not DL.any():
        return
    ncomp, labels = scipy.sparse.csgraph.connected_components(
        scipy.sparse.csr_matrix(DL != 0), directed=True, connection="strong")
    for comp in range(ncomp):
        idx = np.flatnonzero(labels == comp)
        block = DL[np.ix_(idx, idx)]
        if not block.any():          # a single output with no loop through it
            continue
        names = tuple(dict.fromkeys(owner[k] for k in idx))
        which = " -> ".join(names + names[:1])
        try:
            # the package's one well-posedness test, on this loop's I - D L
            check_well_posed(block, np.eye(idx.size),
                             f"sysic: algebraic loop through the direct "
                             f"feedthrough of {', '.join(names)} ({which})")
        except WellPosednessError as err:
            raise AlgebraicLoopError(str(err), names) from None


def _check_sysic_args(systems, input_to, name) -> dict:
    """sysic's containers, checked before any parsing: the subsystems as
    StateSpace, in the order given (mu-Tools' systemnames)."""
    if isinstance(systems, str):
        raise TypeError(
            "Parameter systems should be a dict {name: system} in the order of "
            "mu-Tools' systemnames, e.g. {'Process': G, 'Wu': 0.1}, but got the "
            f"string {systems!r}; pass the systems themselves, not their names.")
    if not isinstance(systems, Mapping):
        raise TypeError("Parameter systems should be a dict {name: system}, but "
                        f"got {describe(systems)}.")
    if not isinstance(input_to, Mapping):
        raise TypeError("Parameter input_to should be a dict {subsystem name: "
                        "'[signals]'}, e.g. {'Process': '[u + Wf]'}, but got "
                        f"{describe(input_to)}.")
    if name is not None and not isinstance(name, str):
        raise TypeError(f"Parameter name should be a string or None, but got {describe(name)}.")

    subsystems: dict[str, control.StateSpace] = {}
    for key, value in systems.items():
        _check_name(key, "Parameter systems")
        subsystems[key] = as_statespace(value, f"systems[{key!r}]")

    return subsystems


def _declarations(inputvar, subsystems) -> list:
    """The external inputs of inputvar, each declared once and not a subsystem."""
    declarations = _parse(inputvar, "inputvar", "declaration")
    if not declarations:
        raise SysicError("Parameter inputvar declares no inputs ('[]'); list the "
                         "external inputs, e.g. '[r; n{2}; u]'.")
    seen: dict[str, _Declaration] = {}
    for decl in declarations:
        if decl.name in seen:
            raise SysicNameError(
                f"inputvar: the input {decl.name!r} is declared twice (positions "
                f"{seen[decl.name].pos} and {decl.pos}); give each input its own "
                f"name, or declare one vector input such as {decl.name}{{2}}."
                + _pointer(inputvar, decl.pos))
        if decl.name in subsystems:
            raise SysicNameError(
                f"inputvar: {decl.name!r} is both an external input and the name of "
                "a subsystem, so a signal called that would be ambiguous; rename "
                "the input or the subsystem." + _pointer(inputvar, decl.pos))
        seen[decl.name] = decl

    return declarations


def _signal_sources(subsystems, declarations):
    """Where each named signal sits in s = [y; w] (subsystem outputs, then
    inputs): the sources, the number of subsystem outputs and len(s)."""
    sources: dict[str, _Source] = {}
    offset = 0
    for key, sys in subsystems.items():
        sources[key] = _Source(offset, sys.noutputs, "subsystem")
        offset += sys.noutputs
    ny = offset
    for decl in declarations:
        sources[decl.name] = _Source(offset, decl.width, "input")
        offset += decl.width
    ncols = offset

    return sources, ny, ncols


def _input_routing(subsystems, input_to, sources, ncols) -> np.ndarray:
    """What feeds each subsystem: the rows [L M] of v = L y + M w."""
    for key in input_to:
        if key not in subsystems:
            hint = ""
            if isinstance(key, str) and key.startswith("input_to_") and key[9:] in subsystems:
                hint = f" Drop the prefix: use the key {key[9:]!r}."
            else:
                close = difflib.get_close_matches(str(key), list(subsystems), n=3)
                if close:
                    hint = f" Did you mean {' or '.join(repr(c) for c in close)}?"
            raise SysicNameError(
                f"input_to has an entry for {key!r}, which is not a subsystem.{hint} "
                f"Subsystems: {', '.join(subsystems) or 'none'}.")
    routing_in = []
    for key, sys in subsystems.items():
        if key not in input_to:
            raise SysicNameError(
                f"input_to has no entry for subsystem {key!r} ({sys.ninputs} "
                f"input{'s' if sys.ninputs != 1 else ''}); every subsystem needs one, "
                f"e.g. input_to[{key!r}] = '[u]' (mu-Tools' input_to_{key}).")
        what = f"input_to[{key!r}]"
        text = input_to[key]
        channels = _parse(text, what, "channel")
        rows = [_channel_rows(ch, sources, ncols, what, text) for ch in channels]
        width = sum(r.shape[0] for r in rows)
        if width != sys.ninputs:
            parts = " + ".join(f"{r.shape[0]} ('{ch.label()}')" for ch, r in zip(channels, rows))
            raise SysicWidthError(
                f"{what} = {text!r} gives {width} signal{'s' if width != 1 else ''} "
                f"[{parts or 'none'}], but subsystem {key} has {sys.ninputs} "
                f"input{'s' if sys.ninputs != 1 else ''}; list exactly one signal per "
                "input, in the order of the subsystem's inputs.")
        routing_in.append(np.vstack(rows) if rows else np.zeros((0, ncols)))

    return np.vstack(routing_in) if routing_in else np.zeros((0, ncols))


def _output_routing(outputvar, sources, ncols):
    """The outputs: the rows [P Q] of z = P y + Q w, and their labels."""
    out_channels = _parse(outputvar, "outputvar", "channel")
    if not out_channels:
        raise SysicError("Parameter outputvar lists no outputs ('[]'); write at "
                         "least one channel, e.g. '[Process]'.")
    out_rows = [_channel_rows(ch, sources, ncols, "outputvar", outputvar)
                for ch in out_channels]
    output_labels = []
    for ch, rows in zip(out_channels, out_rows):
        output_labels += indexed_labels(ch.label(), rows.shape[0])

    return np.vstack(out_rows), output_labels


def _stack(subsystems, ny):
    """The subsystems side by side: A, B, C, D of the block-diagonal system,
    the subsystem owning each output, and the state labels."""
    blocks = list(subsystems.values())
    nx = sum(s.nstates for s in blocks)
    nv = sum(s.ninputs for s in blocks)
    A = np.zeros((nx, nx))
    B = np.zeros((nx, nv))
    C = np.zeros((ny, nx))
    D = np.zeros((ny, nv))
    ix = iv = iy = 0
    owner = []
    state_labels = []
    for key, s in subsystems.items():
        n, m, p = s.nstates, s.ninputs, s.noutputs
        A[ix:ix + n, ix:ix + n] = s.A
        B[ix:ix + n, iv:iv + m] = s.B
        C[iy:iy + p, ix:ix + n] = s.C
        D[iy:iy + p, iv:iv + m] = s.D
        owner += [key] * p
        state_labels += [f"{key}_{label}" for label in s.state_labels]
        ix, iv, iy = ix + n, iv + m, iy + p
    return A, B, C, D, owner, state_labels


def sysic(systems, inputvar, outputvar, input_to, *, name=None) -> control.StateSpace:
    """Interconnect systems described by mu-Tools strings (mu-Tools ``sysic``).

    Parameters
    ----------
    systems : dict
        Name -> system, in the order of mu-Tools' ``systemnames``. A system is
        a ``control.StateSpace``, a ``control.TransferFunction`` or a
        constant (a number or a numpy array: a static gain, e.g. ``Wu=0.1``,
        ``Wn=0.01*np.eye(2)``). Continuous time.
    inputvar : str
        The external inputs and their widths, e.g.
        ``'[pertin{1}; f{1}; n{2}; r{1}; a{1}; u{1}]'``; ``{1}`` may be left out.
    outputvar : str
        The outputs, one channel per ``;``: sums and differences of equal-width
        subsystem outputs and external inputs, with optional 1-based channel
        selection and numeric coefficients, e.g. ``'[Wu; Wc; r; Process + Wn]'``,
        ``'[Process(2) - r; 2*n(1)]'``.
    input_to : dict
        Subsystem name -> the string of its inputs (mu-Tools' ``input_to_<name>``),
        written like ``outputvar``; its total width must equal the number of
        inputs of the subsystem. Every subsystem needs an entry.
    name : str, optional
        Name of the returned system.

    Returns
    -------
    control.StateSpace
        The interconnection. Its states are the states of the subsystems,
        stacked in the order of ``systems`` and named ``'<subsystem>_<state>'``;
        its inputs follow ``inputvar`` (``'r'``, or ``'n[0]', 'n[1]'`` for a
        vector); its outputs are named after their channel in ``outputvar``
        (``'Wu'``, ``'Wc[0]', 'Wc[1]'``, ``'Process + Wn[0]'``, ...). Labels
        count from 0 as python-control does, while selections in the strings
        count from 1 as MATLAB does.

    Raises
    ------
    TypeError
        If an argument has the wrong type.
    SysicSyntaxError
        If a string cannot be parsed (the message shows the position).
    SysicNameError
        For an unknown signal (with close matches suggested), a missing or
        unknown ``input_to`` entry, a duplicated input, or a name that is both
        an input and a subsystem. It is also a ``KeyError``.
    SysicWidthError, ChannelIndexError
        For a sum of signals of different widths, an ``input_to`` string whose
        width differs from the subsystem's number of inputs, or a channel
        selection out of range (``ChannelIndexError`` is also an ``IndexError``).
    AlgebraicLoopError
        If the direct feedthrough terms form a loop that is not well posed
        (``I - D L`` singular); the message names the subsystems in the loop.

    Notes
    -----
    Write the stacked subsystems as ``x' = A x + B v``, ``y = C x + D v``
    (block-diagonal matrices), the external inputs as ``w``, and the routing
    given by the strings as ``v = L y + M w`` and ``z = P y + Q w``. Then
    ``(I - D L) y = C x + D M w``, which is solved once; the result is exact
    (no minimal realisation, no states dropped or added). A loop through the
    D matrices is reported as algebraic when, on that loop, the smallest
    singular value of ``I - D L`` is below ``1e-12 (1 + ||D L||)``.

    Examples
    --------
    A plant with a tracking error and a measurement as outputs, where the
    reference ``r`` is also passed straight through:

    >>> import control
    >>> from fourdof_edu.interconnect import sysic
    >>> G = control.tf([1], [1, 1])
    >>> P = sysic({'G': G}, '[r; u]', '[r; r - G; G]', {'G': '[u]'})
    >>> P.ninputs, P.noutputs, P.nstates
    (2, 3, 1)
    >>> P.output_labels
    ['r', 'r - G', 'G']
    >>> float(P.D[0, 0]), float(P.D[1, 0])
    (1.0, 1.0)
    """
    subsystems = _check_sysic_args(systems, input_to, name)
    declarations = _declarations(inputvar, subsystems)
    sources, ny, ncols = _signal_sources(subsystems, declarations)
    LM = _input_routing(subsystems, input_to, sources, ncols)
    PQ, output_labels = _output_routing(outputvar, sources, ncols)
    A, B, C, D, owner, state_labels = _stack(subsystems, ny)
    nx, nw = A.shape[0], ncols - ny

    # -- solve the loop equations -------------------------------------------
    L, M = LM[:, :ny], LM[:, ny:]
    P, Q = PQ[:, :ny], PQ[:, ny:]

    DL = D @ L
    _check_loops(DL, owner)
    E = np.eye(ny) - DL
    # y = Yx x + Yw w, from (I - D L) y = C x + D M w.
    Y = np.linalg.solve(E, np.hstack([C, D @ M])) if ny else np.zeros((0, nx + nw))
    Yx, Yw = Y[:, :nx], Y[:, nx:]
    Acl = A + B @ L @ Yx
    Bcl = B @ (L @ Yw + M)
    Ccl = P @ Yx
    Dcl = P @ Yw + Q
    for part, mat in (("A", Acl), ("B", Bcl), ("C", Ccl), ("D", Dcl)):
        if not np.all(np.isfinite(mat)):
            raise AlgebraicLoopError(
                f"sysic: the {part} matrix of the interconnection is not finite; "
                "the loop equations are too badly conditioned to solve. Check the "
                "loops through the D matrices of the subsystems.",
                tuple(subsystems))

    input_labels = []
    for decl in declarations:
        input_labels += indexed_labels(decl.name, decl.width)
    kwargs = {} if name is None else {"name": name}
    return control.StateSpace(Acl, Bcl, Ccl, Dcl,
                              inputs=input_labels,
                              outputs=unique_labels(output_labels),
                              states=state_labels, **kwargs)
