"""A study's report: a summary table and a page of figures from its results (pure).

:func:`summary` gives, per planner setting, the runs, how many passed (succeeded within
1 mm and 0.5 degree, and settled: :class:`sphere_harness.scenario_run.ScenarioResult`), how
many ended in each state or raised, the error medians, 95th percentiles and worst values,
the time to the end and the corrective loops; :func:`markdown` prints it with the settings
side by side. :func:`draw` makes one page (PNG or SVG): the pass rate against each varied
quantity (binned in quantiles of the study), histograms and CDFs of the position and
orientation errors per setting, and the ten worst runs with their seed and case (the input
of ``sphere_sweep replay``).
"""

from __future__ import annotations

from collections import Counter
import math
from pathlib import Path
from typing import Any

import numpy as np

from sphere_harness.scenario_run import ORIENTATION_PASS, POSITION_PASS
from sphere_sweep.study import VARIED

#: Bins of the pass-rate plots (quantiles of the varied quantity over the study).
BINS = 6
WORST = 10


def _values(rows: list[dict[str, Any]], key: str) -> np.ndarray:
    return np.array([r[key] if r.get(key) is not None else np.nan for r in rows], dtype=float)


def _badness(row: dict[str, Any]) -> float:
    """How far a run is from passing: the larger of its errors over the pass marks."""
    if row.get('error'):
        return math.inf
    pos, ang = row.get('position_error'), row.get('orientation_error_deg')
    if pos is None or ang is None or not (math.isfinite(pos) and math.isfinite(ang)):
        return math.inf
    worse = max(pos / POSITION_PASS, ang / math.degrees(ORIENTATION_PASS))
    return worse + (0.0 if row.get('state') == 'succeeded' else 1e6) \
        + (0.0 if row.get('settled') else 1e3)


def by_setting(rows: list[dict[str, Any]]) -> dict[int, list[dict[str, Any]]]:
    out: dict[int, list[dict[str, Any]]] = {}
    for r in rows:
        out.setdefault(int(r['setting']), []).append(r)
    return dict(sorted(out.items()))


def summary(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One summary per setting (see the module docstring)."""
    out = []
    for setting, group in by_setting(rows).items():
        ok = [r for r in group if not r.get('error')]
        pos = 1e3 * _values(ok, 'position_error')
        ang = _values(ok, 'orientation_error_deg')
        done = _values([r for r in ok if r.get('passed')], 'time_to_end')
        loops = _values(ok, 'corrections')
        cpu = _values(ok, 'cpu_total')

        def pct(v, q):
            v = v[np.isfinite(v)]
            return float(np.percentile(v, q)) if v.size else math.nan
        states = Counter(r.get('state') or 'error' for r in group)
        out.append({
            'setting': setting, 'label': group[0].get('setting_label') or 'defaults',
            'runs': len(group), 'passed': sum(bool(r.get('passed')) for r in group),
            'errors': sum(bool(r.get('error')) for r in group),
            'states': dict(sorted(states.items())),
            'succeeded_unsettled': sum(r.get('state') == 'succeeded' and not r.get('settled')
                                       for r in ok),
            'position_error_median_mm': pct(pos, 50), 'position_error_p95_mm': pct(pos, 95),
            'position_error_max_mm': pct(pos, 100),
            'orientation_error_median_deg': pct(ang, 50),
            'orientation_error_p95_deg': pct(ang, 95),
            'orientation_error_max_deg': pct(ang, 100),
            'time_to_success_median_s': pct(done, 50), 'time_to_success_p95_s': pct(done, 95),
            'corrective_loops_median': pct(loops, 50), 'corrective_loops_max': pct(loops, 100),
            'cpu_per_run_median_s': pct(cpu, 50),
        })
    return out


def worst(rows: list[dict[str, Any]], count: int = WORST) -> list[dict[str, Any]]:
    """Return the ``count`` runs farthest from passing (errors first)."""
    return sorted(rows, key=_badness, reverse=True)[:count]


def _fmt(v: Any, digits: int = 3) -> str:
    if isinstance(v, float):
        return '-' if not math.isfinite(v) else f'{v:.{digits}g}'
    return str(v)


def markdown(rows: list[dict[str, Any]]) -> str:
    """Return the summary table (settings side by side) and the ten worst runs, as Markdown."""
    sums = summary(rows)
    if not sums:
        return 'No results yet.\n'
    lines = ['| | ' + ' | '.join(f'setting {s["setting"]}: {s["label"]}' for s in sums) + ' |',
             '|---|' + '---|' * len(sums)]
    rows_out = [
        ('runs', lambda s: s['runs']),
        ('passed (1 mm, 0.5 deg, settled)',
         lambda s: f'{s["passed"]} ({100.0 * s["passed"] / max(1, s["runs"]):.1f} %)'),
        ('final states', lambda s: ', '.join(f'{k} {v}' for k, v in s['states'].items())),
        ('raised (error rows)', lambda s: s['errors']),
        ('succeeded but not settled', lambda s: s['succeeded_unsettled']),
        ('position error median / p95 / max [mm]', lambda s: ' / '.join(_fmt(s[k]) for k in (
            'position_error_median_mm', 'position_error_p95_mm', 'position_error_max_mm'))),
        ('orientation error median / p95 / max [deg]', lambda s: ' / '.join(
            _fmt(s[k]) for k in ('orientation_error_median_deg', 'orientation_error_p95_deg',
                                 'orientation_error_max_deg'))),
        ('time to success median / p95 [s]', lambda s: ' / '.join(
            _fmt(s[k]) for k in ('time_to_success_median_s', 'time_to_success_p95_s'))),
        ('corrective loops median / max', lambda s: ' / '.join(
            _fmt(s[k]) for k in ('corrective_loops_median', 'corrective_loops_max'))),
        ('CPU per run, median [s]', lambda s: _fmt(s['cpu_per_run_median_s'])),
    ]
    for name, get in rows_out:
        lines.append(f'| {name} | ' + ' | '.join(str(get(s)) for s in sums) + ' |')
    lines += ['', f'Worst {WORST} runs (replay one with `sphere_sweep replay STUDY --case N '
              '--setting S`):', '',
              '| case | setting | seed | state | position [mm] | orientation [deg] | loops | '
              'why |', '|---|---|---|---|---|---|---|---|']
    for r in worst(rows):
        why = r.get('error') or r.get('message') or ''
        why = why.replace('|', '/').replace('\n', ' ')
        lines.append(f'| {r["case"]} | {r["setting"]} | {r["seed"]} | {r.get("state")} | '
                     f'{_fmt(1e3 * r["position_error"] if r.get("position_error") is not None else math.nan)} | '  # noqa: E501
                     f'{_fmt(r.get("orientation_error_deg") if r.get("orientation_error_deg") is not None else math.nan)} | '  # noqa: E501
                     f'{r.get("corrections")} | {why[:90]} |')
    return '\n'.join(lines) + '\n'


def varied(rows: list[dict[str, Any]]) -> list[str]:
    """Return the drawn quantities that vary over the study."""
    out = []
    for key in VARIED:
        v = _values(rows, key)
        v = v[np.isfinite(v)]
        if v.size and float(v.max() - v.min()) > 1e-12 * max(1.0, float(np.abs(v).max())):
            out.append(key)
    return out


def pass_rate_bins(rows: list[dict[str, Any]], key: str, bins: int = BINS
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(bin centres, pass rate, runs) of ``key`` in quantile bins (booleans: two bins)."""
    v = _values(rows, key)
    passed = np.array([bool(r.get('passed')) for r in rows])
    good = np.isfinite(v)
    v, passed = v[good], passed[good]
    uniq = np.unique(v)
    if uniq.size <= 2:
        edges = np.append(uniq, np.inf)
        idx = np.searchsorted(uniq, v)
        centres = uniq
    else:
        edges = np.unique(np.quantile(v, np.linspace(0.0, 1.0, bins + 1)))
        idx = np.clip(np.searchsorted(edges, v, side='right') - 1, 0, edges.size - 2)
        centres = 0.5 * (edges[:-1] + edges[1:])
    n = np.bincount(idx, minlength=centres.size)[:centres.size]
    k = np.bincount(idx, weights=passed.astype(float), minlength=centres.size)[:centres.size]
    with np.errstate(invalid='ignore', divide='ignore'):
        rate = np.where(n > 0, k / np.maximum(n, 1), np.nan)
    return centres, rate, n


def draw(rows: list[dict[str, Any]], out: str | Path, title: str = '') -> Path:
    """Draw the report page (``out``: .png or .svg)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter
    out = Path(out)
    groups = by_setting(rows)
    keys = varied(rows)
    ncols = 4
    nrows = max(1, math.ceil(len(keys) / ncols)) + 2
    fig = plt.figure(figsize=(4.2 * ncols, 3.0 * nrows), constrained_layout=True)
    grid = fig.add_gridspec(nrows, ncols)
    fig.suptitle(title or f'{len(rows)} runs, {len(groups)} setting(s)')
    for i, key in enumerate(keys):
        ax = fig.add_subplot(grid[i // ncols, i % ncols])
        for setting, group in groups.items():
            x, rate, n = pass_rate_bins(group, key)
            ax.plot(x, 100.0 * rate, 'o-', label=f'setting {setting}')
        ax.set_xlabel(key)
        ax.set_ylabel('passed [%]')
        ax.set_ylim(-5, 105)
        ax.grid(alpha=0.3)
        if i == 0 and len(groups) > 1:
            ax.legend(fontsize=7)
    row = nrows - 2
    for j, (key, scale, unit, mark) in enumerate((
            ('position_error', 1e3, 'mm', 1e3 * POSITION_PASS),
            ('orientation_error_deg', 1.0, 'deg', math.degrees(ORIENTATION_PASS)))):
        hist = fig.add_subplot(grid[row, 2 * j])
        cdf = fig.add_subplot(grid[row, 2 * j + 1])
        plotted = False
        for setting, group in groups.items():
            v = scale * _values(group, key)
            v = np.sort(v[np.isfinite(v) & (v > 0.0)])      # (log scale: exact zeros left out)
            if not v.size:
                continue
            low = max(float(v.min()), 1e-6 * mark)
            hist.hist(np.clip(v, low, None), bins=np.geomspace(low, max(float(v.max()),
                      low * 10), 30), alpha=0.6, label=f'setting {setting}')
            cdf.step(v, np.arange(1, v.size + 1) / v.size, where='post',
                     label=f'setting {setting}')
            plotted = True
        for ax in (hist, cdf):
            if plotted:
                ax.set_xscale('log')
                ax.xaxis.set_minor_formatter(NullFormatter())     # (no crowded labels)
            ax.axvline(mark, color='k', ls='--', lw=0.8)
            ax.set_xlabel(f'final {key.replace("_deg", "")} [{unit}] (dashed: pass mark)')
            ax.grid(alpha=0.3)
        hist.set_ylabel('runs')
        cdf.set_ylabel('fraction of runs')
        if len(groups) > 1:
            cdf.legend(fontsize=7)
    table = fig.add_subplot(grid[nrows - 1, :])
    table.axis('off')
    cells = [[str(r['case']), str(r['setting']), str(r['seed']), str(r.get('state')),
              _fmt(1e3 * r['position_error']) if r.get('position_error') is not None else '-',
              _fmt(r['orientation_error_deg']) if r.get('orientation_error_deg') is not None
              else '-', str(r.get('corrections')),
              (r.get('error') or r.get('message') or '')[:70]] for r in worst(rows)]
    if cells:
        t = table.table(cellText=cells, colLabels=['case', 'setting', 'seed', 'state',
                                                   'pos [mm]', 'orient [deg]', 'loops', 'why'],
                        loc='center', cellLoc='left')
        t.auto_set_font_size(False)
        t.set_fontsize(7)
        t.auto_set_column_width(list(range(8)))
    table.set_title(f'the {WORST} worst runs (sphere_sweep replay STUDY --case N --setting S)')
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
