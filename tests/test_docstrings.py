# test_docstrings.py - numpydoc validation of every public name
"""numpydoc validation of the docstring of every public name.

As python-control checks its own docstrings (``control/tests/docstrings_test.py``),
every name listed in a module's ``__all__`` (the functions and classes, and each
class's own public methods and properties) is validated with
:func:`numpydoc.validate.validate`.  Each object is one test case, so a failure
names the object and prints every error found in its docstring.

Checked codes (:data:`CODES`): the substantive ones (a parameter or a return
value without a description, a parameter without a type, undocumented or
unknown parameters, a summary in the third person), and the others that cost
little to keep (a missing docstring, summary or Returns section, a summary
that does not start with a capital letter or end with a period, descriptions
that do not end with a period, parameters out of order, layout of sections).
A dataclass documents its fields under Attributes; they count as its
parameters.
"""

import ast
import dataclasses
import importlib
import inspect
import pkgutil
import warnings

import numpydoc.docscrape
import numpydoc.validate
import pytest

import ncsftc_control

# The codes this test enforces (numpydoc.validate.ERROR_MSGS has the texts).
# Not enforced: ES01 (extended summary), EX01 (examples), SA01 (See Also) and
# GL02/GL03 (a blank line before the closing quotes, a layout many docstrings
# here keep).
CODES = (
    # substantive
    'RT03',  # return value has no description
    'PR01',  # parameters not documented
    'PR07',  # parameter has no description
    'SS05',  # summary starts with a third-person verb
    'PR04',  # parameter has no type
    'RT02',  # first line of Returns should contain only the type
    'PR08',  # parameter description does not start with a capital letter
    'RT04',  # return description does not start with a capital letter
    # cheap to keep
    'PR02',  # unknown (documented but absent) parameters
    'PR03',  # parameters documented in another order than the signature's
    'PR05', 'PR06',  # type ends with '.'; 'integer'/'boolean'/'string'
    'PR09', 'RT05',  # parameter / return description does not end with '.'
    'PR10',  # no space before the colon in 'name : type'
    'RT01',  # a function or method that returns something has no Returns section
    'GL01', 'GL05', 'GL06', 'GL07', 'GL09', 'GL10',  # layout, sections, directives
    'GL08',  # no docstring
    'SS01', 'SS02', 'SS03', 'SS04', 'SS06',  # the one-line summary
    'SA02', 'SA03', 'SA04',  # See Also entries
    'YD01',  # generator without a Yields section
)


def _modules():
    """Return the package, its subpackages and their public modules (and private
    ones exporting names), found by walking the package's folders."""
    mods = [ncsftc_control]
    infos = pkgutil.walk_packages(ncsftc_control.__path__, prefix='ncsftc_control.')
    for info in sorted(infos, key=lambda m: m.name):
        mod = importlib.import_module(info.name)
        last = info.name.rsplit('.', 1)[1]
        if not last.startswith('_') or getattr(mod, '__all__', None):
            mods.append(mod)
    return mods


def _class_members(cls):
    """Yield ``(name, member)`` for the public methods and properties `cls` defines."""
    for name, member in vars(cls).items():
        if name.startswith('_'):
            continue
        if isinstance(member, (staticmethod, classmethod)):
            member = member.__func__
        if inspect.isfunction(member) or isinstance(member, property):
            yield name, member


def public_objects():
    """Return the dotted path of every public function, class, method and property.

    Each object is listed once, under the module that defines it (names a module
    re-exports, as the package's ``__init__`` does, are checked where they are
    defined).

    Returns
    -------
    list of str
        The paths, sorted, in the form ``numpydoc.validate.validate`` imports.
    """
    paths = set()
    for mod in _modules():
        for name in mod.__all__:
            obj = getattr(mod, name)
            if not (inspect.isfunction(obj) or inspect.isclass(obj)):
                continue  # data (PAPER_GAINS, SCENARIOS, __version__)
            if not obj.__module__.startswith('ncsftc_control'):
                continue
            path = f'{obj.__module__}.{obj.__qualname__}'
            paths.add(path)
            if inspect.isclass(obj):
                paths.update(f'{path}.{member}' for member, _ in _class_members(obj))
    return sorted(paths)


def _dataclass_fields(cls, doc):
    """Check a dataclass's fields: documented under Parameters or Attributes.

    A dataclass's generated ``__init__`` takes its fields, which the house style
    documents as Attributes; numpydoc looks only under Parameters, so its PR01
    and PR02 are replaced by this check, and the field entries get the
    parameter checks (type, description).
    """
    errors = []
    documented = {}
    for section in ('Parameters', 'Other Parameters', 'Attributes'):
        for entry in doc[section]:
            for name in entry.name.split(','):
                documented[name.strip()] = entry
    fields = [f.name for f in dataclasses.fields(cls) if f.init]
    missing = [name for name in fields if name not in documented]
    if missing:
        errors.append(('PR01', f'Fields {missing} not documented'))
    unknown = [name.strip() for entry in doc['Parameters'] for name in entry.name.split(',')
               if name.strip() not in fields]
    if unknown:
        errors.append(('PR02', f'Unknown parameters {unknown}'))
    for name in fields:
        entry = documented.get(name)
        if entry is None:
            continue
        desc = ' '.join(entry.desc).strip()
        if not entry.type:
            errors.append(('PR04', f'Field "{name}" has no type'))
        if not desc:
            errors.append(('PR07', f'Field "{name}" has no description'))
        elif not desc[0].isupper() and desc[0].isalpha():
            errors.append(('PR08', f'Field "{name}" description should start with a capital'))
    return errors


def _errors(path, codes=CODES):
    """Return the ``(code, message)`` pairs numpydoc reports for `path` among `codes`."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')  # docstring-parsing warnings: Sphinx reports them
        result = numpydoc.validate.validate(path)
        errors = result['errors']
        obj = numpydoc.validate.Validator._load_obj(path)
        if inspect.isclass(obj) and dataclasses.is_dataclass(obj):
            errors = [e for e in errors if e[0] not in ('PR01', 'PR02', 'PR03')]
            errors += _dataclass_fields(obj, numpydoc.docscrape.ClassDoc(
                obj, config={'show_class_members': False}))
    return [(code, msg) for code, msg in errors if codes is None or code in codes]


def _check(path):
    errors = _errors(path)
    if errors:
        pytest.fail(f'{path}:\n' + '\n'.join(f'  {code} {msg}' for code, msg in errors),
                    pytrace=False)


@pytest.mark.parametrize('path', public_objects())
def test_numpydoc(path):
    _check(path)


def _data_assignments(mod):
    """Map each name `mod` assigns at its top level to its statement and the next one."""
    body = ast.parse(inspect.getsource(mod)).body
    out = {}
    for i, node in enumerate(body):
        targets = (node.targets if isinstance(node, ast.Assign)
                   else [node.target] if isinstance(node, ast.AnnAssign) else [])
        for target in targets:
            if isinstance(target, ast.Name):
                out[target.id] = (node, body[i + 1] if i + 1 < len(body) else None)
    return out


def public_data():
    """Return ``(module, name)`` of every data name a module's ``__all__`` lists and defines."""
    out = []
    for mod in _modules():
        assigned = _data_assignments(mod)
        for name in mod.__all__:
            obj = getattr(mod, name)
            if not (inspect.isfunction(obj) or inspect.isclass(obj)) and name in assigned:
                out.append((mod.__name__, name))
    return out


def _data_doc(modname, name):
    """Return the documentation of a module-level name, as Sphinx reads it (or '')."""
    mod = importlib.import_module(modname)
    node, following = _data_assignments(mod)[name]
    lines = inspect.getsource(mod).splitlines()
    comment = []
    k = node.lineno - 2                      # the lines just above the assignment
    while k >= 0 and lines[k].lstrip().startswith('#:'):
        comment.insert(0, lines[k].lstrip()[2:].strip())
        k -= 1
    if comment:
        return ' '.join(comment)
    if (isinstance(following, ast.Expr) and isinstance(following.value, ast.Constant)
            and isinstance(following.value.value, str)):
        return following.value.value       # a docstring after the assignment
    return ''


@pytest.mark.parametrize('modname, name', public_data())
def test_data_documented(modname, name):
    # a constant in __all__ has a '#:' comment (or a docstring) for the reference
    assert _data_doc(modname, name).strip(), f'{modname}.{name} has no #: doc comment'


def test_data_check_fails_without_comment():
    # _undocumented_constant below has no comment: the check must see that
    assert _data_doc(__name__, '_undocumented_constant') == ''
    assert _data_doc(__name__, '_documented_constant') == 'A documented constant.'


def test_every_module_has_all():
    # the house style: every public module declares its public names
    for mod in _modules():
        assert isinstance(getattr(mod, '__all__', None), list), mod.__name__
        missing = [name for name in mod.__all__ if not hasattr(mod, name)]
        assert not missing, f'{mod.__name__}.__all__ lists undefined names {missing}'


def test_collects_package_names():
    # the collection reaches functions, classes, methods and properties of every module
    paths = public_objects()
    for expected in ('ncsftc_control.loop.closedloop.create_ncs_iosystem',
                     'ncsftc_control.analysis.agechain.AgeChain',
                     'ncsftc_control.errors.SimulationDivergedError'):
        assert expected in paths
    assert any(p.startswith('ncsftc_control.diagnosis.') and p.count('.') == 3 for p in paths)
    assert len(paths) > 100


_undocumented_constant = (1, 2)

#: A documented constant.
_documented_constant = (1, 2)


# Docstrings that each break one code: the check must report it.
def _bad_rt03(x):
    """Scale a number.

    Parameters
    ----------
    x : float
        The number.

    Returns
    -------
    float
    """
    return 2 * x


def _bad_pr01(x, y):
    """Add two numbers.

    Parameters
    ----------
    x : float
        The first number.

    Returns
    -------
    float
        The sum.
    """
    return x + y


def _bad_pr07(x):
    """Scale a number.

    Parameters
    ----------
    x : float

    Returns
    -------
    float
        Twice `x`.
    """
    return 2 * x


def _bad_ss05(x):
    """Scales a number.

    Parameters
    ----------
    x : float
        The number.

    Returns
    -------
    float
        Twice `x`.
    """
    return 2 * x


def _bad_pr04(x):
    """Scale a number.

    Parameters
    ----------
    x
        The number.

    Returns
    -------
    float
        Twice `x`.
    """
    return 2 * x


def _bad_rt02(x):
    """Scale a number.

    Parameters
    ----------
    x : float
        The number.

    Returns
    -------
    y : float
        Twice `x`.
    """
    return 2 * x


def _bad_pr08(x):
    """Scale a number.

    Parameters
    ----------
    x : float
        the number.

    Returns
    -------
    float
        Twice `x`.
    """
    return 2 * x


def _bad_rt04(x):
    """Scale a number.

    Parameters
    ----------
    x : float
        The number.

    Returns
    -------
    float
        twice `x`.
    """
    return 2 * x


def _good(x):
    """Scale a number.

    Parameters
    ----------
    x : float
        The number.

    Returns
    -------
    float
        Twice `x`.
    """
    return 2 * x


@pytest.mark.parametrize('code', ['RT03', 'PR01', 'PR07', 'SS05', 'PR04', 'RT02', 'PR08', 'RT04'])
def test_check_fails_on_broken_docstring(code):
    path = f'{__name__}._bad_{code.lower()}'
    assert [c for c, _ in _errors(path)] == [code]
    with pytest.raises(pytest.fail.Exception, match=rf'_bad_{code.lower()}:\n  {code} '):
        _check(path)


def test_check_passes_good_docstring():
    assert _errors(f'{__name__}._good') == []
    _check(f'{__name__}._good')
