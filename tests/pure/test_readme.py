"""The README shows the parameter tables as the code has them (bench/run_all.py writes them)."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_readme_parameter_tables_match_code():
    """Each node's table in the README equals the one generated from its parameter table."""
    spec = importlib.util.spec_from_file_location('run_all', ROOT / 'bench/run_all.py')
    run_all = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run_all)
    readme = (ROOT / 'README.md').read_text()
    for name, table in run_all.param_tables().items():
        assert f'<!-- params:{name} -->\n{table}\n<!-- /params:{name} -->' in readme, name


def test_readme_shows_the_two_commands():
    """The README starts with make demo and make test."""
    readme = (ROOT / 'README.md').read_text()
    assert 'make demo' in readme and 'make test' in readme
