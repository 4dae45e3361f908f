"""The spec language: grammar (pyparsing), syntax tree, binding to the core IR, printer."""

from stlc.lang.spec import Spec, load, parse, parse_formula

__all__ = ["Spec", "load", "parse", "parse_formula"]
