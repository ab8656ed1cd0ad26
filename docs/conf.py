# conf.py - Sphinx configuration of the API reference
"""Sphinx configuration: the API reference of every public name, and the docs pages.

The reference is generated from the package itself: one page per public
module (its docstring and a table of the names in its ``__all__`` that it
defines), one page per name (autosummary).  A name a module re-exports is
documented once, in the module that defines it.  Build with::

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

sys.path.insert(0, os.path.abspath('..'))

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


# ----------------------------------------------------------- API pages
def public_modules():
    """Return the names of the public modules of the package, sorted."""
    return sorted(info.name for info in pkgutil.iter_modules(ncsftc_control.__path__)
                  if not info.name.startswith('_'))


def _section(kind):
    return {'function': 'Functions', 'class': 'Classes',
            'exception': 'Exceptions', 'data': 'Data'}[kind]


def _kind(obj):
    if inspect.isclass(obj):
        return 'exception' if issubclass(obj, BaseException) else 'class'
    return 'function' if callable(obj) else 'data'


def _assigned(mod):
    """Return the names a module assigns at its top level (not imports)."""
    tree = ast.parse(inspect.getsource(mod))
    names = set()
    for node in tree.body:
        targets = (node.targets if isinstance(node, ast.Assign)
                   else [node.target] if isinstance(node, ast.AnnAssign) else [])
        names.update(t.id for t in targets if isinstance(t, ast.Name))
    return names


def _home(mod, name):
    """Return the name of the module that defines ``mod.name``."""
    obj = getattr(mod, name)
    if inspect.isclass(obj) or inspect.isfunction(obj):
        return obj.__module__
    if name in _assigned(mod):
        return mod.__name__
    for other in public_modules():       # data re-exported from another module
        src = importlib.import_module(f'ncsftc_control.{other}')
        if getattr(src, name, None) is obj and name in _assigned(src):
            return src.__name__
    return mod.__name__


def module_page(modname):
    """Return the reST of the page of module `modname`."""
    mod = importlib.import_module(f'ncsftc_control.{modname}')
    full = mod.__name__
    groups = {'function': [], 'class': [], 'exception': [], 'data': []}
    elsewhere = []
    for name in mod.__all__:
        obj = getattr(mod, name)
        home = _home(mod, name)
        if home != full:
            elsewhere.append((name, home))
            continue
        groups[_kind(obj)].append(name)
    lines = [full, '=' * len(full), '', f'.. automodule:: {full}',
             '', f'.. currentmodule:: {full}', '']
    for kind, names in groups.items():
        if not names:
            continue
        template = ('autosummary/class.rst' if kind in ('class', 'exception')
                    else 'autosummary/base.rst')
        lines += [f'.. rubric:: {_section(kind)}', '', '.. autosummary::',
                  '   :toctree: generated', f'   :template: {template}', '']
        lines += [f'   {name}' for name in names] + ['']
    if elsewhere:
        lines += ['.. rubric:: Re-exported', '']
        lines += [f'* :obj:`{home}.{name}`' for name, home in elsewhere]
        lines += ['']
    return '\n'.join(lines)


def write_api_pages():
    """Write ``api/<module>.rst`` for every public module, afresh.

    The directory is rebuilt at every build, so a renamed or removed name
    leaves no stale page behind (autosummary writes ``api/generated``).
    """
    here = os.path.dirname(os.path.abspath(__file__))
    outdir = os.path.join(here, 'api')
    shutil.rmtree(outdir, ignore_errors=True)
    os.makedirs(outdir)
    mods = public_modules()
    pages = {m: module_page(m) for m in mods}
    pages['index'] = '\n'.join(
        ['API reference', '=============', '',
         'One page per module; each lists the public names the module defines.',
         'Every name of the package namespace (``import ncsftc_control as nc``)',
         'is documented in its module.', '',
         '.. toctree::', '   :maxdepth: 1', ''] + [f'   {m}' for m in mods] + [''])
    for name, text in pages.items():
        with open(os.path.join(outdir, f'{name}.rst'), 'w', encoding='utf-8') as fh:
            fh.write(text)


# written when the configuration is read, before Sphinx looks for source files
write_api_pages()
