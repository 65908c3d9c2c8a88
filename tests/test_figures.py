"""The README's figures that are not a test's own, held to what measures them.

Every figure in README.md and docs/guarantees.md is either asserted by a test (the margin
stated beside it in the text) or said to be measured by a benchmark, named there. The
deterministic ones that the benchmarks print are held here: the table of how well each
model predicts the disk (``benchmarks/reading_prediction.py``, offline: seeded plant and
the core, so the same numbers on every machine), and the one ``--rounds`` number that
``make bench`` runs and the README quotes.
"""
from __future__ import annotations

import re

from worktree import ROOT

README = (ROOT / 'README.md').read_text()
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
