"""The README's figures that are not a test's own, held to what measures them.

Every figure in README.md and docs/guarantees.md is either asserted by a test (the margin
stated beside it in the text) or said to be measured by a benchmark, named there. The
deterministic ones that the benchmarks print are held here: the table of how well each
model predicts the disk (``studies/reading_prediction.py``, offline: seeded plant and
the core, so the same numbers on every machine), and the one ``--rounds`` number that
``make bench`` runs and the README quotes.
"""
from __future__ import annotations

import re
import sys

import pytest

from worktree import ROOT

README = (ROOT / 'README.md').read_text()
TABLE_HEAD = '| rig | protocol | elastic model | `model -/+ h` | reading model |'
MARGIN_DEG = 0.01   # the README's table (two decimals) against the offline run


def _pair(cell: str) -> tuple[float, float]:
    rms, largest = re.match(r'\s*([\d.]+) / ([\d.]+)', cell).groups()
    return float(rms), float(largest)


@pytest.fixture(scope='module')
def offline_rows():
    sys.path.insert(0, str(ROOT / 'studies'))
    try:
        import reading_prediction
    finally:
        sys.path.remove(str(ROOT / 'studies'))
    return reading_prediction.table()


def test_the_readmes_prediction_table_is_the_offline_one(offline_rows):
    lines = README[README.index(TABLE_HEAD):].splitlines()[2:2 + len(offline_rows)]
    assert len(lines) == 6
    for line, row in zip(lines, offline_rows):
        cells = [c.strip() for c in line.strip().strip('|').split('|')]
        assert cells[1] == row['protocol'], line
        for cell, key in zip(cells[2:5], ('elastic', 'half_width', 'auto')):
            rms, largest = _pair(cell)
            assert rms == pytest.approx(row[key][0], abs=MARGIN_DEG), (line, key, row[key])
            assert largest == pytest.approx(row[key][1], abs=MARGIN_DEG), (line, key, row[key])
        if '(' in cells[4]:
            assert f'({row["auto_kind"]})' in cells[4]


def test_the_readmes_words_on_that_table(offline_rows):
    # "Prandtl-Ishlinskii alone misses it by 1.4-2.2 deg RMS" on the moment-friction rig
    low, high = (float(v) for v in re.search(
        r'Prandtl-Ishlinskii alone misses it by\s+([\d.]+)–([\d.]+)°\s+RMS', README).groups())
    alone = [row['pi'][0] for row in offline_rows if row['plant'] == 'moment_friction']
    assert low - 0.05 <= min(alone) and max(alone) <= high + 0.05, alone
    # "The floor ... about 0.35 deg RMS": every reading model's RMS within 0.05 deg of it
    assert re.search(r'about 0\.35°\s+RMS', README)
    assert all(abs(row['auto'][0] - 0.35) <= 0.05 for row in offline_rows)


def test_make_bench_runs_the_mechanics_benchmark_with_the_rounds_the_readme_quotes():
    bench = (ROOT / 'benchmarks' / 'bench_mechanics.py').read_text()
    rounds = int(re.search(r'^ROUNDS = (\d+)', bench, re.M).group(1))
    assert "default=ROUNDS" in bench
    make = [line.strip() for line in (ROOT / 'Makefile').read_text().splitlines()
            if 'bench_mechanics.py' in line]
    assert make == ['$(PY) benchmarks/bench_mechanics.py']      # with its default rounds
    assert set(re.findall(r'bench_mechanics\.py --rounds (\d+)', README)) == {str(rounds)}
    assert f'medians of {rounds} interleaved rounds' in README
    # the sweep rows quote the warm-started slow solver first
    for row in [line for line in README.splitlines() if line.startswith('| sweep of 3600')]:
        assert re.search(r'\| [\d ]+× warm-started \(from scratch [\d ]+×\) \|', row), row
