# _deprecated.py - the module paths of the flat layout, kept for one release
"""The import paths of the flat layout (``ncsftc_control.batch``, ...), kept
for one release.

Until version 0.2 the package was 51 flat modules; they now live in
subpackages by domain. Every public name of an old module is still found at
its old path: importing it there forwards to the object at its new home and
warns :class:`DeprecationWarning` naming that home. The table
:data:`OLD_MODULES` maps each old module to the new modules its names moved
to (a module that was split maps to several).

Nothing here is used by the package itself: the package imports only the new
paths, and objects pickled for dask workers carry their new module names.
"""

import importlib
import importlib.abc
import importlib.machinery
import sys
import types
import warnings

__all__ = ['OLD_MODULES', 'forwarder', 'install', 'keep_names', 'warn_moved']

PACKAGE = 'ncsftc_control'

#: Old flat module -> the new modules that hold its public names, searched in
#: order. The four old modules whose names are now subpackages (``design``,
#: ``network``, ``diagnosis``, ``actuators``) are served by the subpackage
#: itself, which forwards the old names it does not export.
OLD_MODULES = {
    'plant': ('blocks.plant',),
    'delay': ('blocks.delay',),
    'reference': ('blocks.reference',),
    'faults': ('blocks.faults', 'blocks.scenarios'),
    'observers': ('blocks.observers',),
    'controllers': ('blocks.controllers',),
    'actuators': ('actuators.estimation', 'blocks.actuator'),
    'allocation': ('actuators.allocation',),
    'vehicle': ('actuators.vehicle',),
    'design': ('design.gains', 'design.placement', 'design.checks', 'design.lmi_loop'),
    'gainchecks': ('design.checks',),
    'lmi': ('design.lmi', 'design.lmi_loop', 'design.lmi_solve', 'design.lmi_observer',
            'design.lmi_controller', 'design.checks', 'studies.reproduce', 'model'),
    'lmi_solve': ('design.lmi_solve',),
    'lmi_observer': ('design.lmi_observer',),
    'lmi_controller': ('design.lmi_controller',),
    'lmi_loop': ('design.lmi_loop',),
    'baseline_design': ('design.baseline',),
    'distributions': ('network.distributions',),
    'loss': ('network.loss',),
    'channel': ('network.channel',),
    'network': ('network.spec', 'network.delaymodels'),
    'delaymodels': ('network.delaymodels',),
    'closedloop': ('loop.closedloop', 'design.lmi_loop'),
    'evaluator': ('loop.evaluator',),
    'simulation': ('loop.simulation',),
    'metrics': ('loop.metrics',),
    'batch': ('loop.batch',),
    'montecarlo': ('loop.tasks', 'loop.metrics', 'loop.montecarlo'),
    'agechain': ('analysis.agechain',),
    'jumpsystem': ('analysis.jumpsystem',),
    'msanalysis': ('analysis.msanalysis',),
    'netanalysis': ('analysis.netanalysis',),
    'netdesign': ('analysis.netdesign',),
    'diagnosis': ('diagnosis.residuals', 'diagnosis.evaluation', 'diagnosis.decision',
                  'diagnosis.thresholds', 'diagnosis.accommodation'),
    'diagnosis_study': ('diagnosis.study', 'diagnosis.calibration', 'diagnosis.runs',
                        'diagnosis.statistics', 'diagnosis.report'),
    'actuator_study': ('studies.actuator_study',),
    'reproduce': ('studies.reproduce',),
    'plotting': ('studies.plotting',),
}


def warn_moved(old, new, stacklevel=3):
    """Warn :class:`DeprecationWarning` that `old` moved to `new`.

    Parameters
    ----------
    old, new : str
        Dotted paths of the old and the new home.
    stacklevel : int, optional
        Passed to :func:`warnings.warn`; the default 3 points at the code
        that used the old path through a module ``__getattr__``.
    """
    warnings.warn(f"{old} moved to {new}; the old path works until version 0.3",
                  DeprecationWarning, stacklevel=stacklevel)


def _find(old, name):
    """Return ``(module path, object)`` of `name` of old module `old`."""
    mods = []
    for new in OLD_MODULES[old]:
        try:
            mods.append(importlib.import_module(f'{PACKAGE}.{new}'))
        except ModuleNotFoundError as exc:
            if exc.name != f'{PACKAGE}.{new}':
                raise
    for mod in mods:
        if name in vars(mod):
            return mod.__name__, vars(mod)[name]
    for mod in mods:       # a name its new module keeps as a deprecated alias
        if '__getattr__' in vars(mod):
            try:
                return mod.__name__, getattr(mod, name)
            except AttributeError:
                pass
    raise AttributeError(f"module '{PACKAGE}.{old}' has no attribute {name!r}")


def forwarder(old, exported=()):
    """Return a module ``__getattr__`` forwarding the names of old module `old`.

    Parameters
    ----------
    old : str
        Name of the old flat module, a key of :data:`OLD_MODULES`.
    exported : iterable of str, optional
        Names the caller exports itself (found without this hook).

    Returns
    -------
    callable
        ``__getattr__(name)`` that finds `name` at its new home, warns
        :class:`DeprecationWarning` and returns the object.
    """
    exported = frozenset(exported)

    def __getattr__(name):  # noqa: N807 - the module hook's name
        if name.startswith('__') or name in exported:
            raise AttributeError(f"module '{PACKAGE}.{old}' has no attribute {name!r}")
        home, obj = _find(old, name)
        warn_moved(f'{PACKAGE}.{old}.{name}', f'{home}.{name}')
        return obj

    return __getattr__


class _ShimLoader(importlib.abc.Loader):
    """Creates the forwarding module of an old flat module path."""

    def __init__(self, old):
        self.old = old

    def create_module(self, spec):
        return types.ModuleType(spec.name)

    def exec_module(self, module):
        homes = ', '.join(f'{PACKAGE}.{new}' for new in OLD_MODULES[self.old])
        module.__doc__ = f"Deprecated path of {homes}."
        module.__getattr__ = forwarder(self.old)
        warn_moved(f'module {PACKAGE}.{self.old}', f'{PACKAGE}.{OLD_MODULES[self.old][0]}',
                   stacklevel=2)


class _ShimFinder(importlib.abc.MetaPathFinder):
    """Finds ``ncsftc_control.<old>`` for the old flat modules that are gone.

    It comes last on :data:`sys.meta_path`, so a real module or subpackage of
    that name (``design``, ``network``, ...) is always found first.
    """

    def find_spec(self, fullname, path=None, target=None):
        pkg, _, old = fullname.rpartition('.')
        if pkg != PACKAGE or old not in OLD_MODULES:
            return None
        return importlib.machinery.ModuleSpec(fullname, _ShimLoader(old))


def install():
    """Put the finder of the old module paths on :data:`sys.meta_path` (once)."""
    if not any(isinstance(f, _ShimFinder) for f in sys.meta_path):
        sys.meta_path.append(_ShimFinder())


class _Package(types.ModuleType):
    """The package module, keeping names that an old module path would shadow."""

    _kept = frozenset()

    def __setattr__(self, name, value):
        # importing the old module ``ncsftc_control.diagnosis_study`` binds the
        # module to the package's attribute of that name; the name means the
        # function ``diagnosis_study`` (as it did), so the binding is skipped
        if name in self._kept and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


def keep_names(package, names):
    """Keep the package attributes `names` from being rebound to old modules.

    Parameters
    ----------
    package : module
        The package module (``sys.modules['ncsftc_control']``).
    names : iterable of str
        Names that are both an old module and a function of the package.
    """
    package.__class__ = _Package
    type.__setattr__(_Package, '_kept', frozenset(names))
