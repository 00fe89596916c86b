"""``make bench``: run every benchmark in bench/ and rewrite the README's results from JSON.

Each ``bench_<name>.py`` writes ``bench/results/<name>.json`` and has ``markdown(data)``; the
README section between ``<!-- bench:<name> -->`` and ``<!-- /bench:<name> -->`` is replaced by
it, so the figures in the README are those of the latest run.
"""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def update_readme(only_existing: bool = False) -> None:
    """Rewrite the marked README sections from the JSON results present."""
    readme = ROOT / 'README.md'
    text = readme.read_text()
    for script in sorted((ROOT / 'bench').glob('bench_*.py')):
        name = script.stem[len('bench_'):]
        result = ROOT / 'bench/results' / f'{name}.json'
        if not result.exists():
            continue
        table = load(script).markdown(json.loads(result.read_text()))
        pattern = re.compile(rf'(<!-- bench:{name} -->\n).*?(<!-- /bench:{name} -->)', re.S)
        text, count = pattern.subn(lambda m: m.group(1) + table + '\n' + m.group(2), text)
        if count == 0:
            print(f'README has no section for bench:{name}', file=sys.stderr)
    text = _param_tables(text)
    readme.write_text(text)


def param_tables() -> dict[str, str]:
    """Markdown of every node's parameter table (the README shows them)."""
    sys.path.insert(0, str(ROOT))
    from sphere_common.param_table import markdown_table
    from sphere_common.robot import ROBOT_TABLE
    from sphere_control.planner_params import PLANNER_TABLE
    from sphere_log.log_params import RECORDER_TABLE, REPLAY_TABLE
    from sphere_sim.sim_params import SIM_TABLE
    n = len(ROBOT_TABLE)
    return {'robot': markdown_table(ROBOT_TABLE), 'planner': markdown_table(PLANNER_TABLE[n:]),
            'sim': markdown_table(SIM_TABLE[n:]), 'recorder': markdown_table(RECORDER_TABLE),
            'replay': markdown_table(REPLAY_TABLE)}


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
