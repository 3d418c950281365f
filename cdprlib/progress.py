"""Progress bars on stderr: tqdm's when asked for, a free no-op otherwise.

Every long loop of cdprlib (the calibration's iterations, the continuation over the
set-points, a study's tasks) takes ``progress: bool`` and calls :func:`progress_bar`. tqdm
is imported only when a bar is shown (its import costs start-up time), and a solve without
one does not pay for a disabled tqdm (~0.2 ms to create, a tenth of a small calibration).
"""

from __future__ import annotations

import sys

__all__ = ["NoBar", "progress_bar"]


class NoBar:
    """The bar of a loop without ``progress``: the tqdm calls cdprlib makes, doing nothing."""

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        pass

    def set_postfix(self, ordered_dict=None, refresh: bool = True, **kwargs) -> None:
        pass

    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def progress_bar(progress: bool, desc: str, unit: str, total: int | None = None, initial: int = 0,
                 notebook: bool = False):
    """A tqdm bar on stderr of ``total`` steps (None: unknown), or a :class:`NoBar` unless ``progress``.

    ``notebook``: tqdm.auto's bar (a widget in Jupyter, text elsewhere), for loops a notebook runs.
    """
    if not progress:
        return NoBar()
    if notebook:
        from tqdm.auto import tqdm
    else:
        from tqdm import tqdm
    return tqdm(total=total, initial=initial, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True,
                mininterval=0.5)
