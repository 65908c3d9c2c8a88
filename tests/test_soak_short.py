"""The soak in its short mode (benchmarks/soak.py --short), as CI runs it.

Promises (docs/guarantees.md, "Load" and "Faults"), all of which must hold on a loaded
machine (no assertion on speed): the model node under a 5 kHz command flood stays up,
builds no backlog (latest wins: predictions late in the flood are no older than early
ones), answers correctly and does not grow in memory; the recorder under 1 kHz on 3 topics
loses no message and its own account says so; nodes killed with SIGKILL and restarted
rejoin; a SIGKILL of the recorder loses at most the last 0.25 s; hostile commands are all
counted as rejected and leave the model node correct. The long soak (one command:
``python benchmarks/soak.py``) runs the same phases for 30 s / 60 s / 3 rounds / 3000 inputs.
"""
from __future__ import annotations

import json
import subprocess
import sys

from conftest import ROOT, node_env, scaled

SOAK = ROOT / 'benchmarks' / 'soak.py'


def test_soak_short_holds(ros_domain, tmp_path):
    results = tmp_path / 'soak.json'
    proc = subprocess.run([sys.executable, str(SOAK), '--short', '--domain', str(ros_domain),
                           '--json', str(results)],
                          env=node_env(), cwd=ROOT, capture_output=True, text=True,
                          timeout=scaled(300))
    print(proc.stdout)
    assert f'ROS_DOMAIN_ID {ros_domain}' in proc.stdout       # the test's own domain
    assert results.is_file(), proc.stdout + proc.stderr
    report = json.loads(results.read_text())
    rows = {row['phase']: row for row in report['rows']}
    assert set(rows) == {'flood', 'record', 'faults', 'bad input'}, rows
    failed = {name: row['details'] for name, row in rows.items() if not row['ok']}
    assert not failed, failed
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'Traceback' not in proc.stderr, proc.stderr

    flood = rows['flood']['details']
    assert flood['commands'] > 0 and flood['predictions'] > 0
    # the rate it reached, said in its row (not the 5 kHz asked: a loaded machine may hold
    # it lower; no bound on speed), and a flood it was: the node could not answer every
    # command, and its account of them adds up (accepted + overwritten = sent)
    print(f"flood: {flood['rate_hz']} commands/s reached of {flood['asked_rate_hz']} asked")
    assert rows['flood']['load'] == (f"{flood['rate_hz'] / 1000:.1f} kHz x "
                                     f"{flood['seconds']:.0f} s model node")
    assert 0 < flood['rate_hz'] <= 1.05 * flood['asked_rate_hz'] == 5250
    assert flood['account_adds_up'] and int(flood['accepted']) + int(flood['overwritten']) == \
        flood['commands_sent']
    assert int(flood['superseded']) + int(flood['overwritten']) > 0
    assert flood['no_backlog'] and flood['max_age_ms'] is None      # no bound on speed
    assert flood['rss_growth_mib'] <= flood['rss_slack_mib']
    record = rows['record']['details']
    assert record['published'] == 15_000                 # 3 topics x 1 kHz x 5 s
    assert record['lost'] == 0 and record['recorded'] == record['published']
    assert record['recorder_says_lost'] == 0 and record['history_depth'] >= record['largest_backlog']
    assert rows['faults']['faults'] == '3 of 3'
    bad = rows['bad input']['details']
    assert bad['tried'] >= 300 and bad['rejected'] > 0 and bad['still_correct']
    # the table the README quotes
    for column in ('load held', 'faults survived', 'bad inputs tried', 'messages lost'):
        assert column in proc.stdout
