"""The README is the front door: it shows the two commands, the whole contract and real files."""
from __future__ import annotations

import re

from conftest import ROOT
from ctr_msgs_py import contract

README = (ROOT / 'README.md').read_text()


def test_two_commands_and_the_ci_calls_the_test_command():
    assert 'make demo' in README and 'make test' in README
    assert 'make test' in (ROOT / '.ci' / 'run').read_text()


def test_contract_table_lists_every_topic_with_its_type():
    for row in contract.TOPICS:
        assert re.search(rf'`{re.escape(row.name)}` \\| `{re.escape(row.type)}`', README), row.name


def test_linked_files_exist():
    for target in re.findall(r'\]\(([^)#]+)\)', README):
        if not target.startswith(('http://', 'https://')):
            assert (ROOT / target).exists(), target
