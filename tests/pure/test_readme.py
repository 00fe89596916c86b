"""The documentation shows the parameter tables as the code has them.

bench/run_all.py writes them into docs/parameters.md, and the README stays short and starts with
the two commands.
"""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_parameter_tables_match_code():
    """Each node's table in docs/parameters.md equals the one generated from its table."""
    spec = importlib.util.spec_from_file_location('run_all', ROOT / 'bench/run_all.py')
    run_all = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run_all)
    readme = (ROOT / 'docs/parameters.md').read_text()
    for name, table in run_all.param_tables().items():
        assert f'<!-- params:{name} -->\n{table}\n<!-- /params:{name} -->' in readme, name


def test_readme_shows_the_two_commands():
    """The README starts with make demo and make test."""
    readme = (ROOT / 'README.md').read_text()
    assert 'make demo' in readme and 'make test' in readme


def test_readme_is_short_and_links_its_details():
    readme = (ROOT / 'README.md').read_text()
    assert len(readme.splitlines()) <= 300
    for doc in ('docs/model.md', 'docs/nodes.md', 'docs/parameters.md', 'docs/benchmarks.md',
                'docs/testing.md', 'docs/recording.md', 'docs/tools.md', 'docs/planning.md',
                'docs/studies.md',
                'docs/live_view.md', 'docs/foxglove_layout.json'):
        assert doc in readme and (ROOT / doc).exists(), doc


def test_benchmark_sections_are_generated_from_their_results():
    """Every benchmark with results has its generated section in docs/benchmarks.md.

    The README's copies of some of them are the same generated text (one source: the JSON).
    """
    import json
    spec = importlib.util.spec_from_file_location('run_all', ROOT / 'bench/run_all.py')
    run_all = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run_all)
    text = (ROOT / 'docs/benchmarks.md').read_text()
    readme = (ROOT / 'README.md').read_text()
    for result in sorted((ROOT / 'bench/results').glob('*.json')):
        script = ROOT / 'bench' / f'bench_{result.stem}.py'
        table = run_all.load(script).markdown(json.loads(result.read_text()))
        section = f'<!-- bench:{result.stem} -->\n{table}\n<!-- /bench:{result.stem} -->'
        assert section in text, result.stem
        if f'<!-- bench:{result.stem} -->' in readme:
            assert section in readme, f'README.md: {result.stem}'
