"""Sphinx extension: the bibliography style of the book.

The paper's own reference list (``book/references.bib``, converted from its revtex source) prints no
titles of journal articles, as Physical Review does. pybtex's standard styles require a title for every
article, so this style is pybtex's ``plain`` with the title made optional; everything else (sorting,
names, journal, volume, pages, year) is unchanged. Registered as the pybtex style ``paper``.
"""

from __future__ import annotations

from pybtex.plugin import register_plugin
from pybtex.style.formatting.plain import Style as PlainStyle
from pybtex.style.template import optional


class PaperStyle(PlainStyle):
    """``plain``, but an entry without a title is printed without one instead of raising."""

    default_sorting_style = "author_year_title"

    def format_title(self, e, which_field, as_sentence=True):
        return optional[super().format_title(e, which_field, as_sentence)]


def setup(app):
    register_plugin("pybtex.style.formatting", "paper", PaperStyle)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
