"""The package's layering, read from its source with ``ast``.

Reference: the data flow the package documents (model -> gains -> blocks ->
network -> loop -> analysis -> diagnosis / actuators -> studies -> cli). Each
module may import only modules of its own layer or below; imports between
the package's modules sit at module level (a function may import lazily only
an optional third-party dependency); the module graph has no circle; no
module is over 800 lines and no function body over 100.
"""

import ast
import pathlib

import pytest

PKG = pathlib.Path(__file__).resolve().parents[1] / 'ncsftc_control'

#: layer of each top-level module or subpackage; lower layers never import
#: higher ones.
LAYERS = {
    '_validation': 0, '_batching': 0, '_docs': 0, '_integrate': 0, '_outputs': 0, '_resources': 0,
    '_compat': 0, '_tasks': 0, '_deprecated': 0, '_frames': 0, 'errors': 0, '_threads': 0,
    'defaults': 0, '_plantfit': 0,
    'model': 1,
    'robot': 2,
    'design': 3,
    'blocks': 4,
    'network': 5,
    'loop': 6,
    'analysis': 7,
    'diagnosis': 8, 'actuators': 8,
    'studies': 9,
    'cli': 10, '__init__': 10,
}


def _modules():
    """Return {dotted name: path} of every module of the package."""
    out = {}
    for path in sorted(PKG.rglob('*.py')):
        rel = path.relative_to(PKG).with_suffix('')
        parts = list(rel.parts)
        if parts[-1] == '__init__' and len(parts) > 1:
            parts = parts[:-1]
        out['.'.join(parts)] = path
    return out


MODULES = _modules()


def _resolve(modname, node):
    """Return the package modules an ``ImportFrom``/``Import`` node names."""
    is_pkg = MODULES[modname].name == '__init__.py'
    here = modname.split('.') if is_pkg else modname.split('.')[:-1]
    if modname == '__init__':
        here = []
    targets = []
    if isinstance(node, ast.Import):
        for alias in node.names:
            if alias.name.startswith('ncsftc_control'):
                targets.append(alias.name.split('.', 1)[1] if '.' in alias.name
                               else '__init__')
        return targets
    if node.level == 0:
        if not (node.module or '').startswith('ncsftc_control'):
            return []
        base = (node.module.split('.')[1:])
    else:
        base = here[:len(here) - (node.level - 1)] + (node.module.split('.')
                                                        if node.module else [])
    for alias in node.names:
        cand = '.'.join(base + [alias.name])
        targets.append(cand if cand in MODULES else ('.'.join(base) or '__init__'))
    return targets


def _imports():
    """Return [(module, target, lineno, inside_function)] of package imports."""
    edges = []
    for mod, path in MODULES.items():
        tree = ast.parse(path.read_text())
        funcs = [n for n in ast.walk(tree)
                 if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]
        inner = {id(n) for f in funcs for n in ast.walk(f)
                 if isinstance(n, (ast.Import, ast.ImportFrom))}
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for target in _resolve(mod, node):
                    if target != mod and not mod.startswith(target + '.'):
                        edges.append((mod, target, node.lineno, id(node) in inner))
    return edges


EDGES = _imports()


def _layer(mod):
    return LAYERS[mod.split('.')[0]]


def test_every_module_has_a_layer():
    # a new top-level module or subpackage must be placed in LAYERS
    missing = sorted({m.split('.')[0] for m in MODULES} - set(LAYERS))
    assert missing == []


def test_no_upward_import():
    bad = [f"{m} (layer {_layer(m)}) imports {t} (layer {_layer(t)}) at line {ln}"
           for m, t, ln, _ in EDGES if _layer(t) > _layer(m)]
    assert bad == []


def test_no_package_import_inside_functions():
    bad = [f"{m}:{ln} imports {t} inside a function" for m, t, ln, inner in EDGES if inner]
    assert bad == []


def _cycles(edges):
    """Return the circles of the directed graph `edges` ([(a, b), ...])."""
    graph = {}
    for a, b in edges:
        graph.setdefault(a, set()).add(b)
    state, cycles = {}, []

    def visit(node, stack):
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    return cycles


def test_no_import_circle():
    assert _cycles([(m, t) for m, t, _, _ in EDGES]) == []


def test_circle_finder_finds_known_circles():
    # hand-made graphs: a -> b -> c -> a is one circle, a diamond has none
    assert _cycles([('a', 'b'), ('b', 'c'), ('c', 'a')]) == [['a', 'b', 'c', 'a']]
    assert _cycles([('a', 'b'), ('a', 'c'), ('b', 'd'), ('c', 'd')]) == []


def test_no_module_over_800_lines():
    long = {m: n for m, p in MODULES.items() if (n := len(p.read_text().splitlines())) > 800}
    assert long == {}


def test_no_function_body_over_100_lines():
    long = []
    for mod, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                body = node.body
                if (isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                        and isinstance(body[0].value.value, str)):
                    body = body[1:] or body
                length = node.end_lineno - body[0].lineno + 1
                if length > 100:
                    long.append(f"{mod}.{node.name}: {length} lines")
    assert long == []


@pytest.mark.parametrize('src, target', [
    ('from ..model import NCSModel', 'model'),
    ('from .faults import Step', 'blocks.faults'),
    ('from ..loop import batch', 'loop.batch'),
    ('from ..loop.batch import simulate_batch', 'loop.batch'),
    ('import ncsftc_control.loop.batch', 'loop.batch'),
    ('from ncsftc_control.design import gains', 'design.gains'),
])
def test_resolver_on_known_lines(src, target):
    # the walker itself: relative imports from blocks/plant.py resolve as Python does
    node = ast.parse(src).body[0]
    assert _resolve('blocks.plant', node) == [target]
