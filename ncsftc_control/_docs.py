# _docs.py - one docstring for a method and its overrides
"""Overrides of a documented method share the base class's docstring.

A subclass that overrides ``sample`` (or ``at``, ``lost`` ...) to compute the
same thing for its own distribution keeps the contract of the base method:
same parameters, same return value.  :func:`inherit_docstrings`, called from
the base class's ``__init_subclass__``, gives each such override the base
method's docstring (unless it has a real one of its own), so the contract is
written once and every override is documented in the API reference.
"""

__all__ = []


def inherit_docstrings(cls, base, names):
    """Give `cls`'s overrides of `names` the docstring of `base`'s method.

    An override without a docstring, or one that only points to the base
    method (``"See :meth:`Base.name`."``), gets the base docstring; one
    with a one-line summary of its own keeps that summary, followed by the
    base docstring's description, parameters and returns.  A full docstring
    of its own is kept as it is.
    """
    for name in names:
        fn = cls.__dict__.get(name)
        if fn is None or not callable(fn):
            continue
        doc = getattr(base, name).__doc__ or ''
        own = (fn.__doc__ or '').strip()
        if not own or own.startswith('See :meth:'):
            fn.__doc__ = doc
        elif '\n' not in own:
            fn.__doc__ = own + doc[len(doc.split('\n', 1)[0]):]
