"""The first page and the user guide: size, commands, quick start, pages, links, numbers.

Expected values come from the repository itself: the commands from ``.ci/run``,
the pages from ``docs/``, the design's numbers from ``docs/data/*.json`` and the
reproduction's numbers from the table of ``docs/reproduction.md`` (which
``tests/studies/test_reproduce.py`` checks against the code's own runs).
"""
import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from ncsftc_control.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / 'docs'
README = ROOT / 'README.md'


def _blocks(text, lang):
    """The fenced code blocks of a markdown text in language `lang`."""
    return re.findall(rf'^```{lang}\n(.*?)^```', text, flags=re.M | re.S)


def _section(text, heading):
    """The text of a markdown section, from its heading to the next one of its level."""
    level = heading.split(' ')[0]
    start = text.index(heading + '\n')
    rest = text[start + len(heading) + 1:]
    nxt = re.search(rf'^{level} ', rest, flags=re.M)
    return rest[:nxt.start()] if nxt else rest


def _ci_lines():
    """The command lines of .ci/run (comments and shell options left out)."""
    lines = (ROOT / '.ci' / 'run').read_text().splitlines()
    return [ln for ln in lines if ln.strip() and not ln.startswith(('#', 'set ', 'cd ',
                                                                    'export '))]


def test_readme_size():
    # the brief of the first page: at most 8 KB
    assert len(README.read_bytes()) <= 8192


def test_readme_commands_are_those_ci_runs():
    """README's two commands: the test command is .ci/run's, the first installs and runs.

    Expected: the line of ``.ci/run`` that creates the venv and runs pytest (the
    test command), its venv prefix for the first command, and the reproduce
    parser of the package for the first command's options.
    """
    blocks = _blocks(_section(README.read_text(), '## Install and run'), 'bash')
    assert len(blocks) == 1
    first, second = blocks[0].strip().splitlines()
    ci_test = next(ln for ln in _ci_lines() if 'pytest' in ln)
    assert second == ci_test
    prefix = ci_test[:ci_test.index('pip install')]
    assert first.startswith(prefix + 'pip install -q . && ncsftc ')
    argv = shlex.split(first.split('&& ncsftc ', 1)[1])
    args = build_parser().parse_args(argv)
    assert argv[0] == 'reproduce' and args.out == 'results'
    # the docs build command the README gives installs what .ci/run installs
    ci_docs = next(ln for ln in _ci_lines() if 'sphinx-build' in ln)
    install = ci_docs.split(' && ')[0]
    assert f"`{install} && sphinx-build -E -W --keep-going -b html docs" in README.read_text()
    # getting started shows the same two commands
    guide = _blocks((DOCS / 'getting-started.md').read_text(), 'bash')[0]
    assert guide.strip().splitlines() == [first, second]


def test_quick_start_runs(tmp_path):
    """The README's quick start, as written, in a fresh interpreter (Agg backend).

    Expected: exit status 0, the slowest closed-loop pole printed (a negative
    number); the getting-started page shows the same code.  (Its run time is a
    benchmark, not a test: see docs/benchmarks.md.)
    """
    code = _blocks(_section(README.read_text(), '## Quick start'), 'python')[0]
    guide = _blocks(_section((DOCS / 'getting-started.md').read_text(), '## Quick start'),
                    'python')[0]
    assert guide == code
    env = dict(os.environ, MPLBACKEND='Agg')
    proc = subprocess.run([sys.executable, '-c', code], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert float(proc.stdout.split()[-1]) < 0


def _toctree_entries():
    """The entries of every toctree of docs/index.rst, in order."""
    entries, inside = [], False
    for line in (DOCS / 'index.rst').read_text().splitlines():
        if line.startswith('.. toctree::'):
            inside = True
            continue
        if inside and line.strip() and not line.startswith('   '):
            inside = False
        if inside and line.strip() and not line.strip().startswith(':'):
            entries.append(line.strip())
    return entries


def test_every_page_is_in_the_toctree():
    """Each page of docs/ is listed, once, in the explicit (not globbed) reading order."""
    text = (DOCS / 'index.rst').read_text()
    assert ':glob:' not in text
    entries = _toctree_entries()
    assert len(entries) == len(set(entries))
    pages = {p.stem for p in DOCS.glob('*.md')} | {
        p.stem for p in DOCS.glob('*.rst') if p.stem != 'index'}
    assert set(entries) == pages | {'api/index'}
    # the reading order starts with getting started and ends with the reference
    assert entries[0] == 'getting-started' and entries[-1] == 'api/index'


def _links(path):
    """(target file, anchor) of the relative markdown links of a file."""
    text = path.read_text()
    out = []
    for target in re.findall(r'\]\(([^)\s]+)\)', text):
        if re.match(r'[a-z]+://', target):
            continue
        file, _, anchor = target.partition('#')
        out.append(((path.parent / file).resolve() if file else path, anchor))
    return out


def _anchors(path):
    """The heading anchors of a markdown page (levels 1-3, as the docs build makes them)."""
    text = re.sub(r'^```.*?^```', '', path.read_text(), flags=re.M | re.S)  # code
    out = set()
    for title in re.findall(r'^#{1,3} (.+)$', text, flags=re.M):
        slug = re.sub(r'[^\w\- ]', '', title.strip().lower()).replace(' ', '-')
        out.add(slug)
    return out


def test_readme_links_resolve():
    links = _links(README)
    docs_links = [(f, a) for f, a in links if DOCS in f.parents]
    assert len(docs_links) >= 10                     # one per domain, and more
    for file, anchor in links:
        assert file.exists(), file
        if anchor:
            assert anchor in _anchors(file), (file, anchor)


@pytest.mark.parametrize('page', sorted(p.name for p in DOCS.glob('*.md')))
def test_docs_links_resolve(page):
    for file, anchor in _links(DOCS / page):
        if file.suffix == '.rst' and 'api' in file.parts:
            continue                                  # generated at build time
        assert file.exists(), (page, file)
        if anchor and file.suffix == '.md':
            assert anchor in _anchors(file), (page, file, anchor)


def _reproduction_rows():
    """(scenario, config) -> cells of the all-runs table of docs/reproduction.md."""
    rows = {}
    for line in (DOCS / 'reproduction.md').read_text().splitlines():
        cells = [c.strip() for c in line.strip('|').split('|')]
        if len(cells) == 10 and cells[1] in ('ftc', 'noftc', 'adaptive-pi', 'paper-gains'):
            rows[cells[0], cells[1]] = cells
    return rows


def test_readme_results_are_the_reproduction_table():
    """The README's results against docs/reproduction.md's table (checked against the code)."""
    rows = _reproduction_rows()
    assert len(rows) == 16
    results = _section(README.read_text(), '## Results')
    ftc, paper = rows['case1', 'ftc'], rows['case1', 'paper-gains']
    settle = ftc[2].replace(', ', ' s / ')
    assert f'settles in {settle} s' in results
    assert f'final error {float(paper[3]):.2f}' in results
    line = next(ln for ln in results.splitlines() if ln.startswith('| Case 1 tracking'))
    assert f'| {ftc[4]}, ' in line and f'| {paper[4]} rad' in line
    ratio = float(rows['case1', 'noftc'][4]) / float(ftc[4])
    assert f'{ratio:.0f}x better than without FTC' in line
    line = next(ln for ln in results.splitlines() if ln.startswith('| no fault'))
    assert line == (f"| no fault, RMS 5-20 s | {rows['nofault', 'ftc'][6]} | "
                    f"{rows['nofault', 'paper-gains'][6]} |")


def test_network_headline_is_the_design_data():
    """rho, stability and the tracking ratio the README quotes.

    Expected: rho and the certificate from docs/data/robot_exp1_design.json (the
    file ``ncsftc design --network exp`` wrote), the Monte Carlo numbers from the
    table of docs/network.md, whose rho is checked against the same JSON.
    """
    design = json.loads((DOCS / 'data' / 'robot_exp1_design.json').read_text())
    rho = f"{design['analysis']['rho']:.5f}"
    assert design['analysis']['certificate']['ok'] is True
    assert design['analysis']['mean_square_stable'] is True
    assert (design['network'], design['mean_delay_s'], design['protocol']) == (
        'exp', 1.0, 'newest')
    mc = {}
    for line in (DOCS / 'network.md').read_text().splitlines():
        cells = [c.strip() for c in line.strip('|').split('|')]
        if len(cells) == 6 and re.match(r'0\.\d+ \(0\.\d+\) rad', cells[3]):
            mc[cells[0]] = cells
    certified = next(v for k, v in mc.items() if k.startswith('certified'))
    placement = next(v for k, v in mc.items() if k.startswith('effective-rate pole'))
    assert certified[1] == rho
    median = certified[3].split()[0]
    ratio = float(placement[3].split()[0]) / float(median)
    text = ' '.join(_section(README.read_text(), '## Results').split())
    assert f'rho {rho}' in text
    assert f'{float(certified[2]) * 1000:.0f} of 1000 runs of 100 s stable' in text
    assert f'{ratio:.2f}x better tracking (median RMS theta_m {median} rad)' in text
