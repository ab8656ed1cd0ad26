"""Every import path of the flat layout still works, warns, and gives the same object.

Reference: ``tests/data/old_public_names.json`` lists the ``__all__`` of every
public module of the flat layout (43 modules and the package itself), read
from the package at commit 1e82b6c, before the move into subpackages. Each
name must still be importable at its old path; unless the old path is also a
current home (a subpackage named like an old module, exporting the name in
its curated ``__all__``), the access warns ``DeprecationWarning``; and the
object is the one defined at its new home: a function or class is found in
the module named by its ``__module__`` (a module of the new layout, never an
old flat path), a constant is the same object as in one of the new modules.
"""

import importlib
import json
import pathlib
import pickle
import pkgutil
import sys
import warnings

import pytest

import ncsftc_control as nc

OLD = json.loads((pathlib.Path(__file__).parent / 'data' / 'old_public_names.json').read_text())

#: every module of the new layout, by walking the package's folders
NEW_MODULES = {info.name for info in pkgutil.walk_packages(nc.__path__, prefix='ncsftc_control.')}
NEW_MODULES.add('ncsftc_control')

CASES = [(mod, name) for mod, names in sorted(OLD.items()) if mod != '__init__'
         for name in names]


def _fresh_import(path):
    """Import `path` afresh (the shim warns once, when it is created)."""
    for key in [k for k in sys.modules if k == path]:
        del sys.modules[key]
    return importlib.import_module(path)


def _assert_at_new_home(obj, name):
    home = getattr(obj, '__module__', None)
    if home is not None and (isinstance(obj, type) or callable(obj)) and home.startswith(
            'ncsftc_control'):
        assert home in NEW_MODULES, f"{name}: defined in {home}, not a module of the layout"
        mod = sys.modules[home]
        assert getattr(mod, obj.__qualname__.split('.')[0]) is obj or (
            vars(mod).get(name) is obj)
        return
    # a constant: the same object in a module of the new layout (under its
    # name, or under the new name of a renamed constant)
    holders = [m for m in NEW_MODULES
               if any(v is obj for v in vars(importlib.import_module(m)).values())]
    assert holders, f"{name}: not found in any module of the new layout"


def test_reference_covers_the_flat_layout():
    # 43 public modules plus the package: the size of the flat layout
    assert len(OLD) == 44 and sum(len(v) for v in OLD.values()) == 369


@pytest.mark.parametrize('old, name', CASES)
def test_old_path_warns_and_forwards(old, name):
    path = f'ncsftc_control.{old}'
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        mod = importlib.import_module(path)
        obj = getattr(mod, name)
    is_home = path in NEW_MODULES and name in getattr(mod, '__all__', ())
    moved = [w for w in caught if issubclass(w.category, DeprecationWarning)
             and 'moved to' in str(w.message)]
    if not is_home:
        assert moved, f"{path}.{name} gave no DeprecationWarning"
        assert any(f'{path}.{name}' in str(w.message) or f'module {path}' in str(w.message)
                   for w in moved)
    _assert_at_new_home(obj, name)


@pytest.mark.parametrize('old', sorted(m for m in OLD if m != '__init__'
                                        and f'ncsftc_control.{m}' not in NEW_MODULES))
def test_old_module_import_warns_and_names_the_new_home(old):
    path = f'ncsftc_control.{old}'
    with pytest.warns(DeprecationWarning, match=rf'module {path} moved to ncsftc_control\.'):
        _fresh_import(path)


def test_from_import_statement_warns_at_the_caller():
    with pytest.warns(DeprecationWarning) as record:
        from ncsftc_control.batch import simulate_batch  # noqa: F401
    assert any(w.filename == __file__ for w in record)
    assert simulate_batch is nc.loop.batch.simulate_batch


@pytest.mark.parametrize('name', OLD['__init__'])
def test_old_top_level_names(name):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        obj = getattr(nc, name)
    warned = any(issubclass(w.category, DeprecationWarning) for w in caught)
    assert warned == (name not in nc.__all__), name
    if name != '__version__':
        _assert_at_new_home(obj, name)


def test_old_module_attribute_of_the_package():
    # the first use of nc.montecarlo warns (afterwards Python caches it)
    sys.modules.pop('ncsftc_control.montecarlo', None)
    vars(nc).pop('montecarlo', None)
    with pytest.warns(DeprecationWarning, match='module ncsftc_control.montecarlo moved'):
        mod = nc.montecarlo
    with pytest.warns(DeprecationWarning, match="montecarlo.run_monte_carlo moved"):
        fn = mod.run_monte_carlo
    assert fn is nc.loop.montecarlo.run_monte_carlo


def test_unknown_names_raise_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        nc.nope  # noqa: B018
    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        importlib.import_module('ncsftc_control.batch').nope  # noqa: B018
    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        nc.design.nope  # noqa: B018


def test_pickles_carry_the_new_paths():
    # what dask sends to its workers: functions and classes by module path
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', DeprecationWarning)
        old = importlib.import_module('ncsftc_control.montecarlo')
        fn, cls = old.run_monte_carlo, old.Case
    for obj, home in ((fn, b'ncsftc_control.loop.montecarlo'),
                      (cls, b'ncsftc_control.loop.montecarlo')):
        data = pickle.dumps(obj)
        assert home in data
        assert b'ncsftc_control.montecarlo' not in data
        assert pickle.loads(data) is obj
