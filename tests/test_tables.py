"""quadrons.tables: the book's tables as Markdown, headed by symbols, numbers to their precision."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from quadrons import tables
from quadrons.tables import Column, article_table, format_value


def test_values_are_formatted_to_their_precision_and_missing_ones_are_a_dash():
    assert format_value(1134000, ",d") == "1,134,000"
    assert format_value(1134000.0, ",d") == "1,134,000"  # an integral float in an integer column
    assert format_value(np.int64(42), "d") == "42"
    assert format_value(np.float64(3.94171), ".3f") == "3.942"
    assert format_value(-0.0761, ".4f") == "−0.0761"  # a typographic minus
    assert format_value(math.nan, ".3f") == format_value(None) == format_value(np.inf, "g") == "–"
    assert format_value(True) == "yes" and format_value("a|b") == "a\\|b"
    assert format_value(0.1234, ".1%") == "12.3%"


def test_article_table_has_symbols_no_index_and_aligned_columns():
    df = pd.DataFrame({"initial_state": ["LIS", "DIS"], "mu": [0.01, 10.0], "z_mean": [3.94171, 3.05],
                       "n_cells": [1134000, 98], "ignored": [1, 2]}, index=[7, 9])
    md = article_table(df, ["initial_state", "mu", "z_mean", "n_cells",
                            Column("ignored", "extra ($D_0$)", ".1f")], caption="**Table.** Two.").data
    lines = md.splitlines()
    assert lines[0] == "**Table.** Two." and lines[1] == ""
    assert lines[2] == r"| initial state | $\mu$ | $\bar z$ | cells | extra ($D_0$) |"
    assert lines[3] == "|:---|---:|---:|---:|---:|"  # text left, numbers right
    assert lines[4] == "| LIS | 0.01 | 3.942 | 1,134,000 | 1.0 |"
    assert "7" not in lines[4] and len(lines) == 6  # no index column
    # a named index is a column like the others
    named = df.set_index("initial_state")
    assert article_table(named, ["initial_state", "mu"]).data.splitlines()[3] == "| DIS | 10 |"


def test_article_table_names_what_is_wrong():
    df = pd.DataFrame({"mu": [0.1]})
    with pytest.raises(ValueError, match="no header in quadrons.tables.QUANTITIES"):
        article_table(df, ["mu", "mystery"])
    with pytest.raises(ValueError, match="the data have no column 'z_mean'"):
        article_table(df, ["mu", "z_mean"])
    with pytest.raises(ValueError, match="not one mapping"):
        article_table({"mu": 0.1}, ["mu"])
    with pytest.raises(ValueError, match="every row needs 2 entries"):
        tables.markdown_table(["a", "b"], [["1"]])


def test_every_quantity_has_a_header_and_a_valid_format():
    for key, (header, fmt) in tables.QUANTITIES.items():
        assert header.strip(), key
        if fmt:
            format_value(1.0 if not fmt.endswith("d") else 1, fmt)  # raises on a bad specification


def test_a_table_can_be_for_the_web_page_only():
    md = article_table(pd.DataFrame({"mu": [0.1]}), ["mu"], html_only=True).data.splitlines()
    assert md[0] == "```{only} html" and md[-1] == "```" and md[1] == r"| $\mu$ |"
