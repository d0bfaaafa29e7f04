"""Tables for reading: the book's tables as Markdown, with physical symbols for headers and numbers to a stated
precision.

A chapter hands :func:`article_table` its DataFrame (or rows) and the columns to show; each column's header and
format come from :data:`QUANTITIES` (the physical symbol with its unit, the precision the text quotes it to) unless
the call gives its own (:class:`Column`). The result is an :class:`IPython.display.Markdown` pipe table: no index
column, counts with thousands separators, a missing or non-finite value as an en dash, and the paper's values in a
column of their own beside ours where a chapter has them. Markdown renders the same in the HTML and in the PDF
(the book renders cell Markdown as MyST, ``nb_render_markdown_format: myst``), so the table's symbols are set as
mathematics in both.

>>> import pandas as pd
>>> print(article_table(pd.DataFrame({"mu": [0.01, 10.0], "z_mean": [3.9417, 3.0512], "n_cells": [1134000, 98]}),
...                     ["mu", "z_mean", "n_cells"]).data)
| $\\mu$ | $\\bar z$ | cells |
|---:|---:|---:|
| 0.01 | 3.942 | 1,134,000 |
| 10 | 3.051 | 98 |
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["Column", "QUANTITIES", "article_table", "format_value", "markdown_table"]


@dataclass(frozen=True)
class Column:
    """One column of an article table.

    Attributes
    ----------
    key : str
        The column (or row key) it shows.
    header : str
        Its header, Markdown (``"$\\\\bar z$"``); units in parentheses after the symbol.
    fmt : str
        A format specification for its numbers (``".3f"``, ``",d"``, ``"g"``, ``".1%"``); empty: ``str``.
    """

    key: str
    header: str
    fmt: str = ""


#: Header and format of the quantities the chapters tabulate, by the name the library gives them.
QUANTITIES: dict[str, tuple[str, str]] = {
    "initial_state": ("initial state", ""),
    "state": ("initial state", ""),
    "assembly": ("assembly", ""),
    "mu": (r"$\mu$", "g"),
    "initial_phi": (r"$\phi_0$", ".2f"),
    "seed": ("seed", "d"),
    "n_grains": (r"$N$", ",d"),
    "phi": (r"$\phi$", ".4f"),
    "phi_prime": (r"$\phi'$", ".4f"),
    "z_mean": (r"$\bar z$", ".3f"),
    "rattler_fraction": ("rattlers", ".1%"),
    "n_cells": ("cells", ",d"),
    "n_quadrons": ("quadrons", ",d"),
    "cells": ("cells", ",d"),
    "e": (r"$e$", "d"),
    "e_mean": (r"$\bar e$", ".3f"),
    "e_mean_euler": (r"$2\bar z/(\bar z - 2)$", ".3f"),
    "euler_characteristic": (r"$\chi$", "d"),
    "n_islands": ("islands", "d"),
    "n_wrapping_cells": ("wrapping cells", "d"),
    "v_mean": (r"$\bar v$", ".4f"),
    "gamma": (r"$\gamma(e)$", ".3f"),
    "steps": ("DEM steps", ",d"),
    "wall_s": ("wall time (s)", ",.0f"),
    "initial_min_gap": (r"smallest gap ($D_0$)", ".2e"),
    "initial_contact_pressure": ("contact pressure", ".1e"),
    "initial_sweeps": ("events per disc", ",.0f"),
    "initial_pressure_z": (r"$Z = pA/(N k_B T)$", ".3g"),
    "phi_j": (r"$\phi_J$", ".4f"),
    "ks": ("KS distance", ".3f"),
    "ratio": ("ratio", ".3f"),
    "systems": ("assemblies", "d"),
    "acceptance": ("acceptance", ".3f"),
    "aspect": ("mean aspect ratio", ".3f"),
    "p": (r"$p$", ".3f"),
}


def format_value(value: Any, fmt: str = "") -> str:
    """One table entry: ``value`` by ``fmt``; None, NaN and infinities as an en dash; booleans as yes/no; an
    integer format applied to an integral float; text with ``|`` escaped.

    Parameters
    ----------
    value : object
        A number (numpy scalars too), a bool, None, or anything else (shown as ``str(value)``, ``|`` escaped and
        newlines made spaces).
    fmt : str
        A :func:`format` spec for a number (``".3f"``, ``",d"``, ...); a number formatted by it has its minus sign
        written as U+2212. A ``d`` spec given a float with a fraction formats it with ``f`` instead. Empty:
        ``str(value)``.

    Returns
    -------
    str
    """
    if value is None:
        return "–"
    value = _unwrap(value)
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        if isinstance(value, float) and not math.isfinite(value):
            return "–"
        if fmt:
            if fmt.endswith("d") and isinstance(value, float):
                if value != int(value):
                    return format(value, fmt[:-1] + "f").replace("-", "−")
                value = int(value)
            return format(value, fmt).replace("-", "−")
        return str(value)
    text = str(value)
    return text.replace("|", "\\|").replace("\n", " ")


def _unwrap(value: Any) -> Any:
    """A numpy scalar as the Python number it holds; anything else as it is."""
    if hasattr(value, "item") and not isinstance(value, str):
        try:
            return value.item()
        except (TypeError, ValueError):
            pass
    return value


def _is_number(value: Any) -> bool:
    value = _unwrap(value)
    return value is None or (isinstance(value, (int, float)) and not isinstance(value, bool))


def _rows(data: Any) -> list[Mapping[str, Any]]:
    if hasattr(data, "to_dict") and hasattr(data, "columns"):  # a DataFrame: its index as a column if named
        frame = data.reset_index() if any(n is not None for n in getattr(data.index, "names", [None])) else data
        return list(frame.to_dict("records"))
    if isinstance(data, Mapping):
        raise ValueError("data must be a DataFrame or a sequence of rows (mappings), not one mapping")
    return [dict(r) for r in data]


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[str]], align: Sequence[str] | None = None) -> str:
    """A pipe table from formatted ``rows``; ``align`` per column ``"l"`` or ``"r"`` (default right).

    Parameters
    ----------
    headers : sequence of str
        The column headers.
    rows : sequence of sequence of str
        The entries, already formatted (:func:`format_value`), one per header.
    align : sequence of str, optional
        ``"r"`` (right) or anything else (left), one per column; default all right.

    Returns
    -------
    str
        The Markdown table, one line per row, no trailing newline.

    Raises
    ------
    ValueError
        ``align`` or a row of another length than ``headers``.

    Examples
    --------
    >>> print(markdown_table(["a", "b"], [["1", "x"]], align="rl"))
    | a | b |
    |---:|:---|
    | 1 | x |
    """
    align = list(align) if align is not None else ["r"] * len(headers)
    if len(align) != len(headers) or any(len(r) != len(headers) for r in rows):
        raise ValueError(f"every row needs {len(headers)} entries (one per header)")
    rule = ["---:" if a == "r" else ":---" for a in align]
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join(rule) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def article_table(data: Any, columns: Sequence[str | Column], caption: str | None = None, html_only: bool = False):
    """A table for the book: the chosen ``columns`` of ``data``, headed by their symbols, formatted to their
    precision (:data:`QUANTITIES` or the :class:`Column` given).

    Parameters
    ----------
    data : DataFrame or sequence of mappings
        The rows (a DataFrame's named index becomes a column).
    columns : sequence of str or Column
        What to show, in order; a name not in :data:`QUANTITIES` needs a :class:`Column`.
    caption : str, optional
        A line of Markdown put above the table.
    html_only : bool
        Shown on the web page only, not in the PDF (a MyST ``only`` directive around it): for the long tables of
        per-run data that the text summarises, which would take pages of the printed article.

    Returns
    -------
    IPython.display.Markdown
        Its ``data`` is the Markdown text.

    Raises
    ------
    ValueError
        A column that is not in the data, or a name with no entry in :data:`QUANTITIES` and no Column.
    """
    from IPython.display import Markdown

    rows = _rows(data)
    cols: list[Column] = []
    for c in columns:
        if isinstance(c, Column):
            cols.append(c)
        elif c in QUANTITIES:
            cols.append(Column(c, *QUANTITIES[c]))
        else:
            raise ValueError(f"column {c!r} has no header in quadrons.tables.QUANTITIES: give a Column(key, header, "
                             "fmt)")
    present = set().union(*(r.keys() for r in rows)) if rows else set()
    missing = [c.key for c in cols if rows and c.key not in present]
    if missing:
        raise ValueError(f"the data have no column {missing[0]!r} (they have {sorted(map(str, present))})")
    body = [[format_value(r.get(c.key), c.fmt) for c in cols] for r in rows]
    numeric = [all(_is_number(r.get(c.key)) for r in rows) for c in cols]
    text = markdown_table([c.header for c in cols], body, ["r" if n else "l" for n in numeric])
    text = (caption.strip() + "\n\n" if caption else "") + text
    if html_only:
        text = "```{only} html\n" + text + "\n```"
    return Markdown(text)
