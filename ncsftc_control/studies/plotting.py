# plotting.py - figure helpers for scenario results (the paper's Figures 1-11)
"""Figure helpers for :class:`~ncsftc_control.loop.simulation.ScenarioResult`.

The ``draw_*`` functions draw on a given matplotlib ``Axes`` (use them with
``pyplot`` in a notebook); :func:`new_figure` returns a
:class:`matplotlib.figure.Figure` that is not attached to ``pyplot``, so
:mod:`ncsftc_control.studies.reproduce` can save figures from worker processes with
no display and without touching the user's backend.
"""

import numpy as np

__all__ = ['new_figure', 'draw_fault_estimate', 'draw_output',
           'draw_tracking_error', 'save_figure']

#: Line styles: true signal solid black, estimates and outputs in colour.
_TRUE = {'color': 'k', 'lw': 1.4}


def new_figure(nrows=1, ncols=1, *, figsize=(7.0, 3.2), **kwargs):
    """Return ``(fig, axes)`` for a figure not managed by ``pyplot``.

    Parameters
    ----------
    nrows, ncols : int, optional
        Subplot grid (default one axes).
    figsize : tuple of float, optional
        Size in inches.
    **kwargs
        Passed to :meth:`matplotlib.figure.Figure.subplots`.

    Returns
    -------
    fig : matplotlib.figure.Figure
        The new figure (constrained layout).
    axes : matplotlib.axes.Axes or ndarray of Axes
        Its subplots, as :meth:`~matplotlib.figure.Figure.subplots` returns
        them.
    """
    from matplotlib.figure import Figure
    fig = Figure(figsize=figsize, layout='constrained')
    axes = fig.subplots(nrows, ncols, **kwargs)
    return fig, axes


def _check_result(res, name='res'):
    for key in ('t', 'f', 'fhat', 'y', 'yd'):
        if not hasattr(res, key):
            raise TypeError(f"{name} must be a ScenarioResult (with t, f, "
                            f"fhat, y, yd); received {type(res).__name__}")


def draw_fault_estimate(ax, res, *, channel=0, label=None, true=True,
                        **style):
    """Draw the fault ``f`` and its estimate ``fhat`` of one run.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Axes to draw on.
    res : ScenarioResult
        The run (from :func:`~ncsftc_control.loop.simulation.run_scenario`).
    channel : int, optional
        Fault channel (default 0).
    label : str, optional
        Legend label of the estimate (default ``'fault estimate (config)'``).
    true : bool, optional
        Also draw the true fault (default True).
    **style
        Line style of the estimate.

    Returns
    -------
    matplotlib.axes.Axes
        `ax`, drawn on.
    """
    _check_result(res)
    if true:
        ax.plot(res.t, res.f[channel], label='fault f', **_TRUE)
    style.setdefault('lw', 1.1)
    ax.plot(res.t, res.fhat[channel],
            label=label or f'fault estimate ({res.config})', **style)
    ax.set_xlabel('time (s)')
    ax.set_ylabel('fault')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    return ax


def draw_output(ax, res, index, *, label=None, reference=True, ylabel=None,
                **style):
    """Draw output ``y[index]`` and its reference ``yd[index]``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Axes to draw on.
    res : ScenarioResult
        The run (from :func:`~ncsftc_control.loop.simulation.run_scenario`).
    index : int
        Output index (0: theta_m, 1: omega_m for the robot).
    label : str, optional
        Legend label of the output.
    reference : bool, optional
        Also draw the reference (default True).
    ylabel : str, optional
        Axis label with the signal and unit (e.g. ``'theta_m [rad]'``);
        default ``'Y{index + 1}'``.
    **style
        Line style of the output.

    Returns
    -------
    matplotlib.axes.Axes
        `ax`, drawn on.
    """
    _check_result(res)
    if not 0 <= index < res.y.shape[0]:
        raise ValueError(f"index must be in [0, {res.y.shape[0]}); received "
                         f"{index}")
    style.setdefault('lw', 1.1)
    ax.plot(res.t, res.y[index], label=label or f'Y{index + 1} ({res.config})',
            **style)
    if reference:
        ax.plot(res.t, res.yd[index], '--', color='k', lw=1.0,
                label=f'Yd{index + 1}')
    ax.set_xlabel('time (s)')
    ax.set_ylabel(ylabel or f'Y{index + 1}')
    ax.grid(True, alpha=0.3)
    # above the axes, so the legend never covers the curves
    ax.legend(loc='lower center', bbox_to_anchor=(0.5, 1.0), ncol=2, fontsize=8,
              frameon=False)
    return ax


def draw_tracking_error(ax, res, index=0, *, label=None, ylabel=None, **style):
    """Draw ``|y[index] - yd[index]|`` on a log scale.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Axes to draw on.
    res : ScenarioResult
        The run (from :func:`~ncsftc_control.loop.simulation.run_scenario`).
    index : int, optional
        Output index (default 0).
    label : str, optional
        Legend label (default the configuration).
    ylabel : str, optional
        Axis label (default ``'|Y{index + 1} - Yd{index + 1}|'``).
    **style
        Line style.

    Returns
    -------
    matplotlib.axes.Axes
        `ax`, drawn on.
    """
    _check_result(res)
    err = np.abs(res.y[index] - res.yd[index])
    style.setdefault('lw', 1.0)
    ax.semilogy(res.t, np.maximum(err, 1e-8), label=label or res.config,
                **style)
    ax.set_xlabel('time (s)')
    ax.set_ylabel(ylabel or f'|Y{index + 1} - Yd{index + 1}|')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    return ax


def save_figure(fig, path, *, title=None, dpi=110):
    """Save `fig` to `path` (PNG), with an optional title.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or path-like
        Output file.
    title : str, optional
        Figure title (:meth:`~matplotlib.figure.Figure.suptitle`); none by
        default.
    dpi : int, optional
        Resolution (default 110).

    Returns
    -------
    str
        The path written.
    """
    if title:
        fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=dpi)
    return str(path)
