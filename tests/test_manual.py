"""The hand-operated rig (``experiment --manual``): the questions, the parsing and the
unwrapping as pure functions; then the runner with the model node and the recorder over
DDS, fed from a pipe (tests/manual_run.py, shared with tests/test_foxglove.py) and from a
pseudo-terminal.
"""
from __future__ import annotations

import csv
import json
import math
import os
import pty
import select
import subprocess
import sys
import time

import numpy as np
import pytest

from ctr_msgs_py import contract
from ctr_rig_driver.analysis.steps import extract_steps, read_experiment_bag
from ctr_rig_driver.bag import read as bagio
from ctr_rig_driver.experiment.manual_session import (LineReader, ManualSession, ReadAgain, Reading,
                                                      Refused, Stop, instruction, parse_answer,
                                                      unwrap)
from ctr_rig_driver.experiment.protocol import Protocol

import manual_run
from conftest import CONFIG, ROOT

ANSWERS = 'degrees 0 to 360, u: the previous step again, q: stop'


# --------------------------------------------------------------------------- pure

@pytest.mark.parametrize('text, value', [('0', 0.0), (' 62 ', 62.0), ('359.5', 359.5),
                                         ('360', 360.0), ('U', 'u'), ('q', 'q')])
def test_answers_are_parsed(text, value):
    assert parse_answer(text) == value


@pytest.mark.parametrize('text, message', [
    ('', f'no reading typed ({ANSWERS})'),
    ('   ', f'no reading typed ({ANSWERS})'),
    ('abc', f"'abc' is not a disk reading ({ANSWERS})"),
    ('62,5', f"'62,5' is not a disk reading ({ANSWERS})"),
    ('nan', f"'nan' is not a disk reading ({ANSWERS})"),
    ('inf', f"'inf' is not a disk reading ({ANSWERS})"),
    ('-1', "-1 deg is off the disk's scale (0 to 360 deg)"),
    ('360.5', "360.5 deg is off the disk's scale (0 to 360 deg)"),
])
def test_bad_answers_are_refused_with_one_line(text, message):
    with pytest.raises(Refused) as info:
        parse_answer(text)
    assert str(info.value) == message


@pytest.mark.parametrize('typed, reference, expected', [
    (3.0, 355.0, 363.0), (355.0, 3.0, -5.0), (0.0, 388.0, 360.0), (356.0, -35.0, -4.0),
    (62.0, 90.0, 62.0), (360.0, 0.0, 0.0), (0.0, 719.0, 720.0),
])
def test_readings_are_unwrapped_to_the_nearest_turn(typed, reference, expected):
    assert unwrap(typed, reference) == expected


def test_instructions_say_what_to_set():
    assert instruction(53.0, 1) == 'set the indexer to 53 deg, turning forward (CCW)'
    assert instruction(52.000000000001, -1) == 'set the indexer to 52 deg, turning in reverse (CW)'
    assert instruction(360.0, 1) == 'set the indexer to 360 deg (its 0 deg mark), turning forward (CCW)'


def session(step=90):
    return ManualSession(Protocol(step_deg=step, repetitions=1).steps())


def test_session_asks_every_step_and_unwraps_against_the_previous_reading():
    s = session()
    assert s.prompt() == ('step 1/9 (repetition 1/1): set the indexer to 0 deg, turning forward '
                          '(CCW); disk reading [deg]: ')
    for line in ('0', '62', '180', '298', '0', '289', '172', '55', '356'):
        assert isinstance(s.take(line), Reading)
    assert s.readings == manual_run.READINGS
    assert s.prompt() == 'all 9 steps read: Enter to finish, u: read step 9 again: '
    assert s.take('') is None and s.finished


def test_u_reads_the_previous_step_again_and_its_last_reading_counts():
    s = session()
    s.take('0')
    s.take('62')
    assert s.take('u') == ReadAgain(1)
    assert s.prompt() == 'step 2/9 again (the indexer at 90 deg): disk reading [deg]: '
    assert s.take('61') == Reading(1, 61.0, 61.0, again=True)
    assert s.readings[:3] == [0.0, 61.0, None] and s.label() == 'step 3/9'
    assert s.take('u') == ReadAgain(1)   # again, once more: still the previous step
    assert s.take('60').reading_deg == 60.0 and s.asked == 2


@pytest.mark.parametrize('lines, message', [
    (['u'], 'step 1/9: u: no step has been read yet'),
    (['0', 'u', 'u'], 'step 1/9: u: this step is already being read again; type its reading'),
    (['0', 'x'], f"step 2/9: 'x' is not a disk reading ({ANSWERS})"),
    (['0'] * 9 + ['7'], "all 9 steps read: '7' is not an answer (Enter: finish, u: read step 9 again)"),
])
def test_refused_lines_change_nothing(lines, message):
    s = session()
    for line in lines[:-1]:
        s.take(line)
    before = (list(s.readings), s.position, s.again, s.finished)
    with pytest.raises(Refused) as info:
        s.take(lines[-1])
    assert str(info.value) == message
    assert (list(s.readings), s.position, s.again, s.finished) == before


def test_q_stops_and_the_last_question_takes_u_or_the_end():
    s = session()
    s.take('0')
    assert s.take('q') == Stop(1) and not s.finished
    s = session(180)   # 0 180 360 180 0
    for line in ('0', '180', '0', '180', '0'):
        s.take(line)
    assert s.take('u') == ReadAgain(4)
    assert s.take('1').reading_deg == 1.0 and s.last_question
    assert s.take('q') is None and s.finished


def test_line_reader_waits_at_most_its_timeout_and_reads_a_last_line_without_end():
    read_end, write_end = os.pipe()
    reader = LineReader(read_end)
    try:
        assert reader.read(0.01) is None
        os.write(write_end, b'12\r\n3')
        assert reader.read(1.0) == '12' and reader.read(0.01) is None
        os.close(write_end)
        assert reader.read(1.0) == '3'
        with pytest.raises(EOFError):
            reader.read(1.0)
    finally:
        os.close(read_end)


@pytest.mark.parametrize('args, message', [
    (['--plant-param', 'seed=1'], '--plant-param: only for the simulated rig, not with --manual'),
    (['--no-bringup'], '--no-bringup: not with --manual (the runner starts the model node and '
                       'the recorder; the person is the rig)'),
    (['--on-fault', 'resume'], '--on-fault resume: not with --manual (a node that exits stops '
                               'the run; the bag keeps the readings taken)'),
    (['--translation', '0.3'], '--translation: 0.3 m is outside the limits [-0.1, 0.1] m'),
])
def test_options_a_hand_operated_rig_cannot_take_are_refused(tmp_path, capsys, args, message):
    from ctr_rig_driver.experiment import cli as experiment

    out = tmp_path / 'new'
    assert experiment.main(['--config', str(CONFIG), '--manual', '--output', str(out), *args]) == 2
    assert capsys.readouterr().err == f'experiment: {message}\n'
    assert not out.exists()


# --------------------------------------------------------------------------- over DDS

def test_piped_readings_are_recorded_as_typed_and_analysed(piped):
    out = piped['out']
    assert piped['status'] == 0, piped['stdout'] + piped['stderr']
    # a bad line is refused with one line and the run goes on; no prompts from a pipe
    assert piped['stderr'].splitlines() == [manual_run.REFUSED], piped['stderr']
    assert 'disk reading [deg]' not in piped['stdout'] + piped['stderr']

    bag = bagio.read_bag(out / 'bag')
    typed = [math.degrees(msg.data) % 360 for _, msg in bag[contract.RIG_DISK_READING]]
    assert typed == pytest.approx(manual_run.TYPED)
    stamped = [msg.position[0] for _, msg in bag[contract.RIG_DISK_READING_STAMPED]]
    assert stamped == [msg.data for _, msg in bag[contract.RIG_DISK_READING]]
    for (_, state), (_, disk) in zip(bag[contract.RIG_JOINT_STATES],
                                     bag[contract.RIG_DISK_READING_STAMPED]):
        assert list(state.name) == list(contract.JOINT_NAMES)
        assert list(state.velocity) == [0.0, 0.0] and state.header.stamp == disk.header.stamp
    inputs = [x for _, x, _ in Protocol(step_deg=90, repetitions=1).steps()]
    assert [msg.data for _, msg in bag[contract.ROTATION_COMMAND]] == pytest.approx(inputs)

    summary = json.loads((out / 'summary.json').read_text())
    p = summary['protocol']
    assert (p['steps'], p['settled_steps'], p['segmentation'], p['model_source']) == \
        (9, 9, 'commands', 'bag')
    big = summary['largest_forward_reverse_difference']
    assert (big['value_deg'], big['at_input_deg']) == pytest.approx((9.0, 270.0))
    assert summary['message_counts'] == bagio.topic_counts(out / 'bag')
    assert summary['calibration'] is not None
    with open(out / 'twist.csv') as f:
        rows = list(csv.DictReader(f))
    # step 3 was read again after 'u': its last reading (180, not 175) counts
    assert [float(r['reading_deg']) for r in rows] == pytest.approx(manual_run.READINGS)
    record = json.loads((out / 'experiment.json').read_text())
    assert record['processes'] == {'model node': 0, 'recorder': 0}
    assert record['plant_overrides'] == {} and record['steps_done'] == 9


class Terminal:
    """A process on a pseudo-terminal: what it writes, and lines typed into it."""

    def __init__(self, args, env):
        self.master, slave = pty.openpty()
        self.proc = subprocess.Popen(args, stdin=slave, stdout=slave, stderr=slave, env=env,
                                     cwd=ROOT, start_new_session=True)
        os.close(slave)
        self.seen = ''

    def expect(self, text, timeout=60.0) -> str:
        """Read until ``text`` has been written; returns everything up to it."""
        deadline = time.monotonic() + timeout
        while text not in self.seen and time.monotonic() < deadline:
            ready, _, _ = select.select([self.master], [], [], 0.1)
            if ready:
                try:
                    self.seen += os.read(self.master, 4096).decode(errors='replace')
                except OSError:   # the process has closed the terminal
                    break
        assert text in self.seen, self.seen
        before, _, self.seen = self.seen.partition(text)
        return before + text

    def type(self, line):
        os.write(self.master, (line + '\n').encode())

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(10)
        os.close(self.master)


def test_terminal_prompts_refuses_a_typo_reads_again_and_q_keeps_the_bag(ros_domain, tmp_path):
    from worktree import node_env

    out = tmp_path / 'run'
    term = Terminal([sys.executable, '-m', 'ctr_rig_driver.experiment', '--config', str(CONFIG),
                     '--manual', '--step', '90', '--repetitions', '1', '--output', str(out)],
                    node_env())
    try:
        intro = term.expect('disk reading [deg]: ')
        assert 'u: read the previous step again; q: stop (the bag is kept).' in intro
        assert intro.endswith('step 1/9 (repetition 1/1): set the indexer to 0 deg, turning '
                              'forward (CCW); disk reading [deg]: ')
        term.type('O')   # a letter for a zero
        assert "experiment: step 1/9: 'O' is not a disk reading" in term.expect('disk reading [deg]: ')
        term.type('0')
        assert 'set the indexer to 90 deg' in term.expect('disk reading [deg]: ')
        term.type('u')
        assert 'step 1/9 again (the indexer at 0 deg)' in term.expect('disk reading [deg]: ')
        term.type('1')
        assert 'step 2/9 (repetition 1/1)' in term.expect('disk reading [deg]: ')
        term.type('62')
        assert 'set the indexer to 180 deg' in term.expect('disk reading [deg]: ')
        term.type('q')
        done = term.expect(f'analyze it with: analyze {out / "bag"})')
        assert 'experiment: stopped (q) at step 3/9; 2 of 9 steps read' in done
        assert term.proc.wait(30) == 130
    finally:
        term.close()
    steps = extract_steps(read_experiment_bag(out / 'bag'))
    assert steps.segmentation == 'commands'
    np.testing.assert_allclose(np.degrees(steps.input), [0.0, 90.0, 180.0], atol=1e-9)
    np.testing.assert_allclose(np.degrees(steps.reading[:2]), [1.0, 62.0])   # the last of step 1
    assert steps.settled.tolist() == [True, True, False]   # step 3 asked, not read
    record = json.loads((out / 'experiment.json').read_text())
    assert record['interrupted'] and record['steps_done'] == 2
    assert not (out / 'summary.json').exists()
