"""Progress bars for long work (tqdm), one place to configure them."""

from __future__ import annotations

from tqdm import tqdm

__all__ = ["progress_bar"]


def progress_bar(**kwargs):
    """A tqdm bar with the project's defaults (``mininterval`` 0.5 s, dynamic width).

    Parameters
    ----------
    **kwargs
        Keyword arguments of :class:`tqdm.tqdm` (``iterable``, ``total``, ``desc``, ``disable``, ...); they override
        the defaults.

    Returns
    -------
    tqdm.tqdm
    """
    kwargs.setdefault("mininterval", 0.5)
    kwargs.setdefault("dynamic_ncols", True)
    return tqdm(**kwargs)
