"""Progress bars of the command-line tools (tqdm): k/N, rate and ETA on stderr, silent when asked or piped.

:func:`progress_bar` is on only when ``quiet`` is false, there is something to count and stderr is a
terminal, so logs, CI output and tests see the tools' ordinary lines, never bar redraws. :func:`say`
prints a line without breaking a bar.
"""

from __future__ import annotations

import sys
from typing import Any

from tqdm import tqdm


def progress_bar(total: int | None, description: str, quiet: bool = False, unit: str = "it", **options: Any) -> tqdm:
    """A tqdm bar over ``total`` steps on stderr; disabled under ``quiet`` or when stderr is not a terminal."""
    enabled = not quiet and total != 0 and sys.stderr.isatty()
    return tqdm(total=total, desc=description, unit=unit, disable=not enabled, file=sys.stderr, leave=False,
                dynamic_ncols=True, **options)


def say(bar: tqdm, message: str, quiet: bool = False) -> None:
    """Print ``message`` on stdout above the bar (unless ``quiet``)."""
    if quiet:
        return
    if bar.disable:
        print(message, flush=True)
    else:
        bar.write(message, file=sys.stdout)
