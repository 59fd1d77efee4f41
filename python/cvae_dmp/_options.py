"""Option types of the ``cvae-dmp`` command line, checked while the options are parsed, so
before any work: finite numbers in every form (``-5e-1`` and ``-1E2`` are numbers, not
options), bounded counts and seeds. A bad value ends in argparse's usage message and exit
status 2, naming the option."""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable

from cvae_dmp.errors import shown

__all__ = ["MAX_SEED", "Parser", "count", "number", "seed"]

#: The largest seed an option takes (the robot environments seed with 32 bits).
MAX_SEED = 2**32 - 1
#: A negative number in any form Python's ``float`` reads: ``-1``, ``-.5``, ``-5e-1``, ``-1E2``.
NEGATIVE_NUMBER = re.compile(r"^-(\d[\d_]*\.?[\d_]*|\.\d[\d_]*)([eE][-+]?\d+)?$")


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` that reads an argument like ``-5e-1`` as a number, not as an
    option (argparse alone knows ``-5`` and ``-0.5`` only); its subparsers are of this class
    too."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER


def number(text: str) -> float:
    """A finite number (``float`` syntax), for ``type=`` of an option.

    Raises
    ------
    argparse.ArgumentTypeError
        For text that is not a number, or NaN or an infinity.
    """
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {shown(text)}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"not a finite number: {shown(text)}")
    return value


def count(low: int, high: int) -> Callable[[str], int]:
    """The ``type=`` of an integer option in ``[low, high]``.

    Parameters
    ----------
    low, high : int
        The bounds (inclusive); ``high`` caps counts that would run for hours.

    Returns
    -------
    callable
        Text to int; raises ``argparse.ArgumentTypeError`` for other text or values.
    """

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:  # also for more digits than Python converts
            raise argparse.ArgumentTypeError(f"expected an integer, got {shown(text)}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(
                f"expected an integer in [{shown(low)}, {shown(high)}], got {shown(value)}"
            )
        return value

    return parse


#: The ``type=`` of a seed option: an integer in ``[0, MAX_SEED]``.
seed = count(0, MAX_SEED)
