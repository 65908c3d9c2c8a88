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


def test_make_test_load_is_documented_and_always_kills_its_busy_loops():
    makefile = (ROOT / 'Makefile').read_text()
    assert 'make test-load' in README and '\ntest-load:' in makefile
    recipe = makefile.split('\ntest-load:', 1)[1].split('\n\n', 1)[0]
    assert recipe.count('$(BUSY_LOOP) &') == 2                    # one per core
    assert "trap 'kill $$one $$two" in recipe and 'EXIT' in recipe  # however the suite ends
    assert "BUSY_LOOP := $(PYTHON) -c 'while True: pass'" in makefile


def test_the_recorder_defaults_the_readme_states_are_the_recorders():
    from ctr_rig_driver.nodes.recorder import PARAMETERS

    assert f"`flush_period` ({PARAMETERS['flush_period'].default:g} s)" in README
    assert f"`qos_depth` ({PARAMETERS['qos_depth'].default})" in README
