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

    An override keeps its own docstring unless it is empty or only points
    to the base method (``"See :meth:`Base.name`."``).
    """
    for name in names:
        fn = cls.__dict__.get(name)
        if fn is None or not callable(fn):
            continue
        own = (fn.__doc__ or '').strip()
        if not own or own.startswith('See :meth:'):
            fn.__doc__ = getattr(base, name).__doc__
