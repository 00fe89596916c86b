"""The repository stands alone.

Its model description is its own, and nothing cites files outside it.
"""

from pathlib import Path
import re
import subprocess

ROOT = Path(__file__).resolve().parents[2]
#: the team's reference folder beside a checkout, or its model page (pieces, so that this file
#: does not match itself)
OUTSIDE = re.compile('|'.join([r'\.\./' + 'shared', r'\bshared/' + '[A-Za-z]', 'MODEL' + r'\.md']))


def test_nothing_cites_files_outside_the_repository():
    files = subprocess.run(['git', 'ls-files'], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    hits = []
    for name in files:
        path = ROOT / name
        if path.suffix in ('.png', '.mcap', '.svg', '.db3') or not path.is_file():
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        hits += [f'{name}:{n}' for n, line in enumerate(text.splitlines(), 1)
                 if OUTSIDE.search(line)]
    assert not hits, hits


def test_model_page_covers_the_misprints_with_evidence():
    text = (ROOT / 'docs/model.md').read_text()
    for needle in ('(I Omega + K) x Omega', 'N^-T', 'K = -mu I gamma0', 'atan2(-num, -den)',
                   'x = -2 sin y', 'test_misprints.py'):
        assert needle in text, needle
    readme = (ROOT / 'README.md').read_text()
    assert 'docs/model.md' in readme


def test_colcon_test_runs_every_pure_test_file():
    """Each package's setup.cfg lists the pure tests `colcon test` runs for it.

    Together they are every file of tests/pure, each once.
    """
    import configparser
    listed = []
    for cfg in sorted(ROOT.glob('src/*/setup.cfg')):
        parser = configparser.ConfigParser()
        parser.read(cfg)
        if parser.has_option('tool:pytest', 'testpaths'):
            listed += [Path(p).name for p in parser.get('tool:pytest', 'testpaths').split()]
    present = sorted(p.name for p in (ROOT / 'tests/pure').glob('test_*.py'))
    assert sorted(listed) == present
