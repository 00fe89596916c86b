"""The lint of `make lint` does what .flake8 says: its plugins are installed and their checks fire.

A configuration that selects a plugin's codes while the plugin is missing lints nothing and
passes; so this test lints a small file with one known finding per plugin, with the
repository's own configuration.
"""

from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[2]

BAD = '''"""A module with one finding per plugin"""

import sys
import os

from sphere_common import rotations


def list(values):
    """returns the values."""
    return dict(a=values, b=sys.argv, c=os.sep, d=rotations, e="double")
'''

EXPECTED = {
    'A001': 'flake8-builtins',          # a function named like a builtin
    'C408': 'flake8-comprehensions',    # dict(...) instead of a literal
    'D400': 'flake8-docstrings',        # summary without a period
    'D401': 'flake8-docstrings',        # 'returns': not imperative
    'D403': 'flake8-docstrings',        # not capitalised
    'I100': 'flake8-import-order',      # os after sys
    'Q000': 'flake8-quotes',            # double quotes
}


def test_every_plugin_of_the_configuration_reports_its_finding(tmp_path):
    bad = tmp_path / 'bad_module.py'
    bad.write_text(BAD)
    out = subprocess.run([sys.executable, '-m', 'flake8', '--config', str(ROOT / '.flake8'),
                          str(bad)], capture_output=True, text=True, cwd=ROOT)
    codes = {line.split(': ')[1].split()[0] for line in out.stdout.splitlines() if ': ' in line}
    missing = {code: plugin for code, plugin in EXPECTED.items() if code not in codes}
    assert not missing, f'checks that did not fire (plugin missing?): {missing}\n{out.stdout}'


def test_the_repository_is_clean_under_its_configuration():
    out = subprocess.run([sys.executable, '-m', 'flake8', 'src', 'tests', 'bench', 'scripts'],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stdout + out.stderr
