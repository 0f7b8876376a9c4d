"""How ``rabbit-pin`` reads its command line: the parser class (errors as one line, each
value option once, negative numbers in any notation) and the types of the options' values,
each refusing what makes no sense before any work."""

from __future__ import annotations

import argparse
import math
import re


class ArgumentError(Exception):
    """A command line that argparse refuses (printed by ``main`` as one line, exit 1)."""


class StoreOnce(argparse._StoreAction):
    """The store action of every option that takes a value: given twice, it is refused (argparse
    would keep the last one silently: ``--rise 0.1 --rise 0.3`` climbed 0.3)."""

    def __call__(self, parser, namespace, values, option_string=None):
        given = vars(namespace).setdefault("_given", set())
        if self.dest in given and option_string is not None:
            parser.error(
                f"{option_string} given twice ({getattr(namespace, self.dest)!r}, then "
                f"{values!r}); expected it once"
            )
        given.add(self.dest)
        setattr(namespace, self.dest, values)


#: The sign of the rise each step command takes: climb up, descend down, walk level.
RISE_SIGNS = {"climb": 1.0, "descend": -1.0, "walk": 0.0}


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are exceptions (one line from ``main``, no usage dump),
    whose value options may be given once (:class:`StoreOnce`) and which reads "-1e-3" and
    "-inf" as values (argparse's own reader knows only "-1" and "-1.5" and takes the others
    for options)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.register("action", None, StoreOnce)
        self.register("action", "store", StoreOnce)
        # a number, or a range LO:HI (--torso-range -0.35:0.35)
        number = r"((\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|inf|infinity|nan)"
        self._negative_number_matcher = re.compile(rf"^-{number}(:-?{number})?$", re.IGNORECASE)

    def add_argument(self, *args, **kwargs):
        """As argparse's; a string option (no type, no choices) refuses an empty value."""
        if kwargs.get("action") in (None, "store") and "type" not in kwargs:
            if "choices" not in kwargs:
                kwargs["type"] = nonempty(f"a value for {kwargs.get('metavar', args[0])}")
        return super().add_argument(*args, **kwargs)

    def error(self, message: str):
        # "argument --stairs: 0: expected ..." -> "--stairs 0: expected ..."
        message = re.sub(r"^argument (\S+): ('[^']*'|\S+): ", r"\1 \2: ", message)
        raise ArgumentError(f"{message} (see {self.prog} --help)")

    def parse_args(self, args=None, namespace=None):
        out = super().parse_args(args, namespace)
        vars(out).pop("_given", None)
        sign = RISE_SIGNS.get(getattr(out, "command", None))
        if sign is not None and math.copysign(1.0, out.rise) * (out.rise != 0.0) != sign:
            want = {1.0: "> 0 (up)", -1.0: "< 0 (down)", 0.0: "0 (level ground)"}[sign]
            other = {v: k for k, v in RISE_SIGNS.items()}[
                math.copysign(1.0, out.rise) * (out.rise != 0.0)
            ]
            self.error(
                f"{out.command} --rise {out.rise:g}: expected a rise {want}; that rise is "
                f"`rabbit-pin {other}`'s"
            )
        return out


def nonempty(what: str):
    """A type: a non-empty string (a path, a name, an address), named ``what`` if empty."""

    def check(value: str) -> str:
        if not value.strip():
            raise argparse.ArgumentTypeError(f"{value!r}: expected {what}, not an empty string")
        return value

    return check


def finite(text: str) -> float:
    """A finite float (NaN and infinities refused)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a finite number")
    return v


def positive(text: str) -> float:
    """A finite float > 0."""
    v = finite(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"{v:g}: expected a finite number > 0")
    return v


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None


def positive_int(text: str) -> int:
    v = _integer(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"{v}: expected an integer >= 1")
    return v


def nonnegative_int(text: str) -> int:
    v = _integer(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"{v}: expected an integer >= 0")
    return v


def at_most(high: float, why: str, integer: bool = False):
    """A type: a number > 0 (an integer >= 1 with ``integer``) and at most ``high``."""

    def check(text: str):
        v = positive_int(text) if integer else positive(text)
        if v > high:
            raise argparse.ArgumentTypeError(f"{text}: expected at most {high:g} ({why})")
        return v

    return check


def within(high: float, why: str):
    """A type: a finite number of magnitude at most ``high``."""

    def check(text: str) -> float:
        v = finite(text)
        if abs(v) > high:
            raise argparse.ArgumentTypeError(f"{text}: expected at most {high:g} in size ({why})")
        return v

    return check


def value_range(text: str) -> tuple[float, float]:
    """LO:HI, two finite numbers with LO < HI."""
    parts = text.split(":")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"{text!r}: expected LO:HI, e.g. -0.35:0.35")
    lo, hi = (finite(v) for v in parts)
    if not lo < hi:
        raise argparse.ArgumentTypeError(f"{text!r}: expected LO < HI")
    return lo, hi


def port(text: str) -> int:
    v = _integer(text)
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"{v}: expected a TCP port, 0 .. 65535")
    return v
