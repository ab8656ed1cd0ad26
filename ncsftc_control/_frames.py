# _frames.py - results as pandas DataFrames and as short, readable tables
"""Results as :class:`pandas.DataFrame` and as readable summaries.

Every result object of the package (network analysis and design, Monte Carlo
and diagnosis studies, LMI info) builds its ``to_dataframe()`` with
:func:`frame`, its ``_repr_html_`` (the table Jupyter shows) with
:func:`html_summary` and its ``repr`` with :func:`short_repr`, so all of them
look alike and none prints a dump of arrays. A result class gets both
displays from :class:`SummaryDisplay` by defining ``_summary()``.
"""

import html
import numbers

import numpy as np
import pandas as pd

__all__ = ['frame', 'summary_items', 'html_summary', 'short_repr', 'describe_value',
           'SummaryDisplay']


def frame(rows, columns=None):
    """Return the records `rows` as a DataFrame.

    Parameters
    ----------
    rows : iterable of dict
        One record per row (the ``rows()`` of a result).
    columns : sequence of str, optional
        Column order; by default the keys in order of first appearance.

    Returns
    -------
    pandas.DataFrame
        One row per record; a value missing from a record is NaN.
    """
    rows = list(rows)
    if columns is None:
        columns = list(dict.fromkeys(k for r in rows for k in r))
    return pd.DataFrame.from_records(rows, columns=list(columns))


def describe_value(value, digits=6):
    """Return a short text for `value`: numbers in full, arrays by shape.

    Parameters
    ----------
    value : object
        A scalar, string, array, sequence, mapping or None.
    digits : int, optional
        Significant digits of a float (default 6).

    Returns
    -------
    str
        ``'0.98792'``, ``'array (6, 6)'``, ``'dict of 3'``, ...
    """
    if value is None or isinstance(value, (str, bool, np.bool_)):
        return str(value)
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return f'{float(value):.{digits}g}'
    if isinstance(value, np.ndarray):
        if value.size == 1:
            return describe_value(value.reshape(-1)[0].item(), digits)
        return f'array {tuple(value.shape)}'
    if isinstance(value, dict):
        return f'dict of {len(value)}'
    if isinstance(value, (list, tuple)):
        if len(value) <= 4 and all(isinstance(v, (numbers.Number, str)) for v in value):
            return '(' + ', '.join(describe_value(v, digits) for v in value) + ')'
        return f'{type(value).__name__} of {len(value)}'
    return type(value).__name__


def summary_items(obj, names):
    """Return ``[(name, text)]`` of the attributes `names` of `obj` that exist.

    Parameters
    ----------
    obj : object
        The result object.
    names : iterable of str
        Attribute names, in display order.

    Returns
    -------
    list of (str, str)
        Each present attribute with :func:`describe_value` of its value.
    """
    out = []
    for name in names:
        if hasattr(obj, name):
            out.append((name, describe_value(getattr(obj, name))))
    return out


def html_summary(title, items, table=None):
    """Return an HTML table of `items` under `title`, for ``_repr_html_``.

    Parameters
    ----------
    title : str
        Heading (the class name and a few words).
    items : iterable of (str, str)
        Rows of the key/value table.
    table : pandas.DataFrame, optional
        A further table shown below (for example the per-case summary).

    Returns
    -------
    str
        The HTML fragment.
    """
    body = ''.join(f'<tr><th style="text-align:left">{html.escape(str(k))}</th>'
                   f'<td style="text-align:left">{html.escape(str(v))}</td></tr>'
                   for k, v in items)
    out = f'<div><strong>{html.escape(title)}</strong><table>{body}</table>'
    if table is not None:
        out += table.to_html(max_rows=30, float_format=lambda v: f'{v:.6g}')
    return out + '</div>'


def short_repr(name, items):
    """Return a one-line ``repr``: ``Name(key=value, ...)``.

    Parameters
    ----------
    name : str
        The class name.
    items : iterable of (str, str)
        Key/value pairs, as from :func:`summary_items`.

    Returns
    -------
    str
        The text.
    """
    return f"{name}(" + ', '.join(f'{k}={v}' for k, v in items) + ')'


class SummaryDisplay:
    """Mixin: a one-line ``repr`` and a Jupyter table from ``_summary()``.

    A result class defines ``_summary()`` (the ``[(name, text)]`` rows, as
    from :func:`summary_items`); it may override ``_summary_title()`` (the
    heading, by default the class name) and ``_summary_table()`` (the table
    below it, by default ``to_dataframe()``). A dataclass using it is
    declared with ``repr=False``, so that its generated ``repr`` does not
    replace this one.
    """

    def _summary(self):
        raise NotImplementedError

    def _summary_title(self):
        return type(self).__name__

    def _summary_table(self):
        return self.to_dataframe()

    def __repr__(self):
        return short_repr(type(self).__name__, self._summary())

    def _repr_html_(self):
        return html_summary(self._summary_title(), self._summary(),
                            table=self._summary_table())
