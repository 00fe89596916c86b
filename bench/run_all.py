"""``make bench``: run every benchmark in bench/ and rewrite the documented results from JSON.

Each ``bench_<name>.py`` writes ``bench/results/<name>.json`` and has ``markdown(data)``; the
section between ``<!-- bench:<name> -->`` and ``<!-- /bench:<name> -->`` (in docs/benchmarks.md)
is replaced by it, so the documented figures are those of the latest run. The parameter tables
between ``<!-- params:<node> -->`` markers (docs/parameters.md) are generated the same way.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
import re
import subprocess
import sys

ROOT = Path(__file__).resolve().parent.parent


def load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def update_readme(only_existing: bool = False) -> None:
    """Rewrite the marked README sections from the JSON results present."""
    for doc in DOCS:
        _update(ROOT / doc, only_existing)


#: The files with generated sections.
DOCS = ('README.md', 'docs/benchmarks.md', 'docs/parameters.md', 'docs/studies.md',
        'docs/two_rotors.md')


def _update(readme: Path, only_existing: bool) -> None:
    text = readme.read_text()
    for script in sorted((ROOT / 'bench').glob('bench_*.py')):
        name = script.stem[len('bench_'):]
        result = ROOT / 'bench/results' / f'{name}.json'
        if not result.exists():
            continue
        module = load(script)
        data = json.loads(result.read_text())
        table = module.markdown(data)
        pattern = re.compile(rf'(<!-- bench:{name} -->\n).*?(<!-- /bench:{name} -->)', re.S)
        text, count = pattern.subn(lambda m: m.group(1) + table + '\n' + m.group(2), text)
        if count == 0 and readme.name == 'benchmarks.md':
            print(f'{readme} has no section for bench:{name}', file=sys.stderr)
        # (a benchmark may fill more sections: sections(data) -> {name: markdown})
        for extra, body in getattr(module, 'sections', lambda _: {})(data).items():
            pattern = re.compile(rf'(<!-- bench:{extra} -->\n).*?(<!-- /bench:{extra} -->)',
                                 re.S)
            text = pattern.sub(lambda m: m.group(1) + body + '\n' + m.group(2), text)
    text = _param_tables(text)
    readme.write_text(text)


def param_tables() -> dict[str, str]:
    """Markdown of every node's parameter table (the README shows them)."""
    from sphere_common.param_table import markdown_table
    from sphere_common.robot import ROBOT_TABLE
    from sphere_control.planner_params import PLANNER_TABLE
    from sphere_log.log_params import RECORDER_TABLE, REPLAY_TABLE
    from sphere_sim.sim_params import SIM_TABLE
    from sphere_viz.viz_params import BRIDGE_TABLE
    n = len(ROBOT_TABLE)
    return {'robot': markdown_table(ROBOT_TABLE), 'planner': markdown_table(PLANNER_TABLE[n:]),
            'sim': markdown_table(SIM_TABLE[n:]), 'recorder': markdown_table(RECORDER_TABLE),
            'replay': markdown_table(REPLAY_TABLE), 'bridge': markdown_table(BRIDGE_TABLE[n:])}


def _param_tables(text: str) -> str:
    for name, table in param_tables().items():
        pattern = re.compile(rf'(<!-- params:{name} -->\n).*?(<!-- /params:{name} -->)', re.S)
        text = pattern.sub(lambda m: m.group(1) + table + '\n' + m.group(2), text)
    return text


def main() -> int:
    if '--readme-only' not in sys.argv:
        for script in sorted((ROOT / 'bench').glob('bench_*.py')):
            print(f'== {script.name}', flush=True)
            subprocess.run([sys.executable, str(script)], cwd=ROOT, check=True)
    update_readme()
    return 0


if __name__ == '__main__':
    sys.exit(main())
