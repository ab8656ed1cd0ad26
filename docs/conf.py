# conf.py - Sphinx configuration of the user guide and the API reference
"""Sphinx configuration: the user guide pages and the API reference.

The reference is generated from the package itself, at every build, and is
grouped by purpose (model, blocks, the loop, gains, the network, ...), not
alphabetically by module. Every public module of the package (found
recursively with :func:`pkgutil.walk_packages`; private ``_x`` modules are
left out) belongs to the group of its subpackage. Each public name, taken
from the ``__all__`` of every module and subpackage, is documented once, at
the module that defines it; the names of the package namespace
(``import ncsftc_control as nc``) link to those homes. Build with::

    pip install -e '.[docs]'
    sphinx-build -E -W --keep-going -b html docs docs/_build/html
"""

import ast
import importlib
import inspect
import os
import pkgutil
import shutil
import sys
import warnings

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

import ncsftc_control  # noqa: E402

project = 'ncsftc_control'
copyright = 'ncsftc_control authors'
release = ncsftc_control.__version__
version = release

extensions = [
    'sphinx.ext.autodoc',
    'sphinx.ext.autosummary',
    'sphinx.ext.mathjax',
    'numpydoc',
    'myst_parser',
]

source_suffix = {'.rst': 'restructuredtext', '.md': 'markdown'}
root_doc = 'index'
exclude_patterns = ['_build', 'data', 'Thumbs.db', '.DS_Store']
templates_path = ['_templates']

autosummary_generate = True
autosummary_imported_members = False
autodoc_typehints = 'none'          # types are in the numpydoc sections
autodoc_member_order = 'bysource'
numpydoc_show_class_members = False  # the class template lists the members
numpydoc_xref_param_type = False
numpydoc_class_members_toctree = False

# headings of the markdown pages become link targets (#section-name)
myst_heading_anchors = 3
myst_enable_extensions = ['dollarmath']

html_theme = 'alabaster'
html_static_path = []
html_theme_options = {'description': 'Fault diagnosis and FTC of networked '
                      'control systems, as python-control blocks'}


# ----------------------------------------------------------- API groups
PACKAGE = ncsftc_control.__name__

#: The reference's groups, in reading order: (page, title, the top-level
#: modules or subpackages it holds, modules shown first in this order, intro).
#: A public module of none of them lands in a last group, "Other modules".
GROUPS = (
    ('model', 'Model and example', ('model', 'robot'), ('model', 'robot'),
     'The plant model (1), its augmented form (9), and the Section 5 robot with '
     'every number the paper prints.'),
    ('blocks', 'Blocks', ('blocks',),
     ('plant', 'delay', 'reference', 'faults', 'scenarios', 'observers', 'controllers',
      'actuator'), None),
    ('loop', 'Loop and runs', ('loop',),
     ('closedloop', 'simulation', 'metrics', 'evaluator', 'batch', 'montecarlo'), None),
    ('design', 'Gains (design)', ('design',),
     ('gains', 'placement', 'checks', 'lmi', 'lmi_solve', 'lmi_observer', 'lmi_controller',
      'lmi_loop', 'baseline'), None),
    ('network', 'The network', ('network',),
     ('distributions', 'loss', 'channel', 'spec', 'delaymodels'), None),
    ('analysis', 'Network analysis and design', ('analysis',),
     ('agechain', 'jumpsystem', 'msanalysis', 'netanalysis', 'netdesign'), None),
    ('diagnosis', 'Diagnosis', ('diagnosis',),
     ('residuals', 'evaluation', 'decision', 'thresholds', 'accommodation', 'study',
      'calibration', 'statistics', 'report'), None),
    ('actuators', 'Actuators', ('actuators',), ('estimation', 'allocation', 'vehicle'), None),
    ('studies', 'Studies and the command line', ('studies', 'cli'),
     ('reproduce', 'plotting', 'actuator_study'), None),
    ('errors', 'Errors and defaults', ('errors', 'defaults'), ('errors', 'defaults'),
     'The exceptions and warnings the package raises, and its default times.'),
)

SECTIONS = (('class', 'Classes'), ('exception', 'Exceptions and warnings'),
            ('function', 'Functions'), ('data', 'Data'))


def _private(modname):
    return any(part.startswith('_') for part in modname.split('.'))


def public_modules():
    """Return the public modules of the package, the package itself first.

    Returns
    -------
    dict
        Full module name -> module, for the package and every module and
        subpackage below it whose dotted path has no private (``_x``) part.
    """
    mods = {PACKAGE: ncsftc_control}
    for info in pkgutil.walk_packages(ncsftc_control.__path__, PACKAGE + '.'):
        if not _private(info.name):
            mods[info.name] = importlib.import_module(info.name)
    return mods


def _exported(mod):
    """Return the public names of ``mod.__all__`` (no dunders)."""
    return [n for n in getattr(mod, '__all__', ()) if not n.startswith('__')]


def _assigned(mod):
    """Return the names a module binds at its top level by assignment."""
    try:
        tree = ast.parse(inspect.getsource(mod))
    except (OSError, TypeError):
        return set()
    names = set()
    for node in tree.body:
        targets = (node.targets if isinstance(node, ast.Assign)
                   else [node.target] if isinstance(node, (ast.AnnAssign, ast.AugAssign))
                   else [])
        for target in targets:
            elts = target.elts if isinstance(target, ast.Tuple) else [target]
            names.update(t.id for t in elts if isinstance(t, ast.Name))
    return names


def _get(mod, name):
    with warnings.catch_warnings():          # a deprecated alias warns when read
        warnings.simplefilter('ignore')
        return getattr(mod, name)


def _home(name, obj, mods, assigned):
    """Return the public module that defines `obj`, exported as `name`."""
    owner = getattr(obj, '__module__', None)
    if (inspect.isclass(obj) or inspect.isroutine(obj)) and owner in mods:
        return owner
    for modname, mod in mods.items():        # data: the module that assigns it
        if name in assigned[modname] and vars(mod).get(name) is obj:
            return modname
    # defined in a private module (or not found): the deepest public module
    # that exports it
    exporters = [m for m, mod in mods.items()
                 if name in _exported(mod) and vars(mod).get(name, obj) is obj]
    return max(exporters, key=lambda m: (m.count('.'), m)) if exporters else None


def _kind(obj):
    if inspect.isclass(obj):
        return 'exception' if issubclass(obj, BaseException) else 'class'
    return 'function' if inspect.isroutine(obj) else 'data'


def collect_names():
    """Return where every public name is documented.

    Returns
    -------
    homes : dict
        Module name -> {name: kind} of the public names it defines.
    links : dict
        ``(exporting module, name)`` -> the home module of that name.
    """
    mods = public_modules()
    assigned = {m: _assigned(mod) for m, mod in mods.items()}
    homes = {m: {} for m in mods}
    links = {}
    for modname, mod in mods.items():
        for name in _exported(mod):
            obj = _get(mod, name)
            home = _home(name, obj, mods, assigned) or modname
            homes[home].setdefault(name, _kind(obj))
            links[modname, name] = home
    return mods, homes, links


def _group_of(modname):
    top = modname.split('.')[1] if '.' in modname else ''
    for group in GROUPS:
        if top in group[2]:
            return group[0]
    return 'other'


def _module_order(group, modname):
    """Sort key: the group's own subpackage first, then its preferred order."""
    parts = modname.split('.')
    preferred = next(g[3] for g in GROUPS if g[0] == group) if group != 'other' else ()
    if parts[1:] == [group]:
        return (0, 0, '')                    # the subpackage itself
    first = (0 if parts[1] == group else 1) if group != 'other' else 0
    rank = preferred.index(parts[-1]) if parts[-1] in preferred else len(preferred)
    return (1, first, rank, modname)


def _heading(text, char):
    return [text, char * len(text), '']


def module_section(modname, names, mod, links):
    """Return the reST of one module's section: docstring and names.

    Parameters
    ----------
    modname : str
        Full name of the module.
    names : dict
        {name: kind} of the names documented here (those it defines).
    mod : module
        The module.
    links : dict
        ``(exporting module, name)`` -> home module.

    Returns
    -------
    list of str
        Lines of reST.
    """
    lines = _heading(f'``{modname}``', '-')
    lines += [f'.. automodule:: {modname}', '   :no-members:', '',
              f'.. currentmodule:: {modname}', '']
    for kind, title in SECTIONS:
        members = [n for n, k in names.items() if k == kind]
        if not members:
            continue
        template = ('autosummary/class.rst' if kind in ('class', 'exception')
                    else 'autosummary/base.rst')
        lines += [f'.. rubric:: {title}', '', '.. autosummary::',
                  '   :toctree: generated', f'   :template: {template}', '']
        lines += [f'   {n}' for n in members] + ['']
    is_pkg = hasattr(mod, '__path__')
    again = [(n, links[modname, n]) for n in _exported(mod)
             if links[modname, n] != modname]
    if again and not is_pkg:                 # a module that re-exports names
        lines += ['.. rubric:: Re-exported here', '']
        lines += [', '.join(f':obj:`~{home}.{n}`' for n, home in again), '']
    return lines


def group_page(group, title, intro, modnames, mods, homes, links):
    """Return the reST of the page of one group of the reference."""
    lines = _heading(title, '=')
    if intro:
        lines += [intro, '']
    lines += ['.. contents:: Modules', '   :local:', '   :depth: 1', '']
    for modname in modnames:
        lines += module_section(modname, homes[modname], mods[modname], links)
    return '\n'.join(lines)


def namespace_page(mods, links):
    """Return the reST of the package namespace: each name, linked to its home."""
    lines = _heading('The package namespace', '=')
    lines += [f'.. automodule:: {PACKAGE}', '   :no-members:', '',
              f'``import {PACKAGE} as nc`` gives these names, each documented at its home '
              'module; the subpackages (``nc.blocks``, ``nc.loop``, ``nc.design``, ...) '
              'export the names of their modules.', '',
              '.. list-table::', '   :header-rows: 1', '', '   * - name',
              '     - documented at']
    for name in _exported(ncsftc_control):
        home = links[PACKAGE, name]
        lines += [f'   * - ``nc.{name}``', f'     - :obj:`{home}.{name}`']
    return '\n'.join(lines + [''])


def write_api_pages():
    """Write ``api/*.rst`` afresh: the index, the namespace and one page per group.

    The directory is rebuilt at every build, so a renamed or removed name
    leaves no stale page behind (autosummary writes ``api/generated``).
    """
    mods, homes, links = collect_names()
    groups = {}
    for modname in mods:
        if modname != PACKAGE:
            groups.setdefault(_group_of(modname), []).append(modname)
    outdir = os.path.join(HERE, 'api')
    shutil.rmtree(outdir, ignore_errors=True)
    os.makedirs(outdir)
    pages = {'namespace': namespace_page(mods, links)}
    order = [g[:2] + (g[4],) for g in GROUPS] + [('other', 'Other modules', None)]
    for page, title, intro in order:
        if page not in groups:
            continue
        modnames = sorted(groups[page], key=lambda m, p=page: _module_order(p, m))
        pages[page] = group_page(page, title, intro, modnames, mods, homes, links)
    toc = [p for p in ['namespace'] + [g[0] for g in order] if p in pages]
    pages['index'] = '\n'.join(
        _heading('API reference', '=')
        + ['Grouped by purpose. Each public name is documented once, at the module that',
           'defines it; the package namespace and the subpackages re-export them.', '',
           '.. toctree::', '   :maxdepth: 2', ''] + [f'   {p}' for p in toc] + [''])
    for name, text in pages.items():
        with open(os.path.join(outdir, f'{name}.rst'), 'w', encoding='utf-8') as fh:
            fh.write(text)


# written when the configuration is read, before Sphinx looks for source files
write_api_pages()
