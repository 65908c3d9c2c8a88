"""Faults: nodes killed with SIGKILL (an unplugged rig, an OOM kill) and restarted.

Promises:
- the rig driver killed and restarted: the model node is unaffected (still answers), the
  restarted driver rejoins the graph without manual steps (the test client's existing
  subscription gets readings again, its existing publisher's commands are obeyed);
- the model node killed and restarted rejoins the same way;
- the experiment runner reports a dead rig driver in words, stops, takes the system down
  and leaves a closed, readable bag holding every command up to the fault;
- the recorder killed with SIGKILL leaves a bag readable up to its last flushed chunk
  (``bagio.read_mcap_tolerant``): per topic a gap-free prefix, at most the last 0.25 s lost.
"""
from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import numpy as np
from rclpy.duration import Duration
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from conftest import CONFIG, scaled, wait_for
from ctr_model.mechanics import solve
from ctr_msgs_py import contract
from ctr_rig_driver.bag import read as bagio
from ctr_rig_driver.experiment.protocol import Protocol
from test_model_node import NODE as MODEL, TUBES, ModelHarness, assert_matches

RIG = ('-m', 'ctr_rig_driver.nodes.rig_driver', '--ros-args', '--params-file', str(CONFIG),
       '-p', 'diagnostics_period:=0.1', '-p', 'plant.rotation_rate:=20.0')
MODEL_ARGS = (*MODEL, '--ros-args', '--params-file', str(CONFIG), '-p', 'diagnostics_period:=0.2')
RIG_STATUS = 'ctr_rig_driver: rig'
SIGKILL_LOSS_S = 0.25   # what a SIGKILL of the recorder may lose (docs/guarantees.md)


def rig_values(diagnostics):
    for array in reversed(diagnostics):
        for status in array.status:
            if status.name == RIG_STATUS:
                return {kv.key: kv.value for kv in status.values}
    return {}


RETRY_PERIOD = 0.5   # s between repeats of an unanswered command (not a deadline)


def predict_with_retry(m, rotation, translation, timeout=20.0):
    """Publish a stamped command every RETRY_PERIOD s until its prediction arrives (a client
    that does not know the node restarted just repeats its command), within ``timeout``
    (scaled); returns the time taken."""
    start = time.monotonic()
    deadline = start + scaled(timeout)
    while time.monotonic() < deadline:
        m.mark()
        stamp = m.send_joint_state(contract.JOINT_NAMES, (rotation, translation))
        answered = m.client.wait_for(lambda: any(
            (js.header.stamp.sec, js.header.stamp.nanosec) == stamp
            for js in m.joints[m._mark['joints']:]), RETRY_PERIOD, scale=False)
        if not answered:
            continue
        _, path, frames = m.wait_prediction(rotation, translation, stamp)
        assert_matches(solve(TUBES, rotation, translation), path, frames)
        return time.monotonic() - start
    raise AssertionError(f'no prediction for ({rotation}, {translation}) within '
                         f'{scaled(timeout):g} s')


def test_rig_driver_killed_model_unaffected_and_driver_rejoins(start_process, ros_client):
    model = start_process(*MODEL_ARGS)
    rig = start_process(*RIG)
    m = ModelHarness(ros_client, model).wait_ready()
    joints = ros_client.collect(JointState, contract.RIG_JOINT_STATES, contract.STATE_QOS)
    diagnostics = m.diagnostics         # the same /diagnostics subscription carries both
    assert ros_client.wait_for(lambda: len(joints) > 5 and rig_values(diagnostics), 20.0), \
        rig.stderr
    predict_with_retry(m, 1.0, 0.02, timeout=5.0)
    assert ros_client.wait_for(
        lambda: rig_values(diagnostics).get('rotation_target') == '1.0', 10.0)

    assert rig.stop(signal.SIGKILL) == -signal.SIGKILL
    # the model node is unaffected: it answers at once, correctly
    predict_with_retry(m, -0.5, 0.0, timeout=5.0)
    assert model.alive()

    killed_at = time.monotonic()
    seen = len(joints)
    rig2 = start_process(*RIG)
    # the same subscription receives the new driver's readings; no re-subscription
    assert ros_client.wait_for(lambda: len(joints) > seen + 5, 20.0), rig2.stderr
    rejoin_s = time.monotonic() - killed_at
    # and the same publisher's commands reach it
    deadline = time.monotonic() + scaled(10.0)
    while time.monotonic() < deadline:
        m.pub_rot.publish(Float64(data=2.0))
        if ros_client.wait_for(lambda: rig_values(diagnostics).get('rotation_target') == '2.0',
                               RETRY_PERIOD, scale=False):
            break
    assert rig_values(diagnostics).get('rotation_target') == '2.0'
    assert ros_client.wait_for(lambda: abs(joints[-1].position[0] - 2.0) < 0.02, 10.0)
    predict_with_retry(m, 2.0, -0.05, timeout=5.0)
    values = m.wait_status(lambda v: v.get('predictions_published', '0') != '0')
    assert values['solve_failures'] == '0' and values['commands_rejected'] == '0'
    assert model.stop() == 0 and rig2.stop() == 0
    assert 'Traceback' not in model.stderr + rig2.stderr
    print(f'rig driver rejoined {rejoin_s:.1f} s after SIGKILL + restart')


def test_model_node_killed_and_restarted_rejoins(start_process, ros_client):
    proc = start_process(*MODEL_ARGS)
    m = ModelHarness(ros_client, proc).wait_ready()
    predict_with_retry(m, 0.3, 0.01, timeout=5.0)
    assert proc.stop(signal.SIGKILL) == -signal.SIGKILL
    killed_at = time.monotonic()
    proc2 = start_process(*MODEL_ARGS)
    m.proc = proc2
    # same harness: same subscriptions and publishers as before the kill
    took = predict_with_retry(m, -1.5, 0.04, timeout=30.0)
    print(f'model node answered {time.monotonic() - killed_at:.1f} s after SIGKILL + restart '
          f'(first command after restart answered within {took:.1f} s)')
    values = m.wait_status(lambda v: v.get('commands_accepted', '0') != '0')
    assert values['commands_rejected'] == '0'
    assert proc2.stop() == 0 and 'Traceback' not in proc2.stderr


# --- the experiment runner ------------------------------------------------------------------


def child_pid(parent: int, module: str, timeout=30.0) -> int:
    """PID of the child of ``parent`` running ``python -m module`` (scaled deadline)."""
    deadline = time.monotonic() + scaled(timeout)
    while time.monotonic() < deadline:
        for entry in Path('/proc').iterdir():
            if not entry.name.isdigit():
                continue
            try:
                stat = (entry / 'stat').read_text()
                cmdline = (entry / 'cmdline').read_bytes().split(b'\0')
            except OSError:
                continue
            ppid = int(stat.rsplit(')', 1)[1].split()[1])
            if ppid == parent and module.encode() in cmdline:
                return int(entry.name)
        time.sleep(0.1)
    raise AssertionError(f'no child {module} of {parent}')


def protocol_inputs(step_deg, repetitions) -> list[float]:
    return [x for _, x, _ in Protocol(step_deg=step_deg, repetitions=repetitions).steps()]


def is_sublist(part, whole) -> bool:
    """Whether ``part`` occurs in ``whole`` as a contiguous run."""
    n = len(part)
    return any(whole[i:i + n] == part for i in range(len(whole) - n + 1))


def test_experiment_reports_dead_rig_driver_stops_and_closes_bag(start_process, ros_client,
                                                                 tmp_path):
    out = tmp_path / 'run'
    commands = ros_client.collect(Float64, contract.ROTATION_COMMAND, contract.COMMAND_QOS)
    proc = start_process('-m', 'ctr_rig_driver.experiment', '--config', str(CONFIG),
                         '--progress', 'lines', '--no-analyze', '--step', '10',
                         '--repetitions', '2', '--output', str(out),
                         '--plant-param', 'hysteresis_width=0', '--plant-param',
                         'friction_noise=0')
    rig_pid = child_pid(proc.proc.pid, 'ctr_rig_driver.nodes.rig_driver')
    total_steps = 2 * (2 * 36 + 1)
    # mid-experiment: after some steps of the sweep
    assert ros_client.wait_for(lambda: len(commands) >= 10 or not proc.alive(), 60.0)
    assert proc.alive(), proc.stop()
    os.kill(rig_pid, signal.SIGKILL)
    killed = len(commands)
    proc.wait_exit(60.0)
    status = proc.stop()
    assert status == 1, (status, proc.stdout, proc.stderr)
    assert 'experiment: rig driver exited with status -9' in proc.stderr, proc.stderr
    assert 'Traceback' not in proc.stdout + proc.stderr

    record = json.loads((out / 'experiment.json').read_text())
    assert killed - 1 <= record['steps_done'] < total_steps
    assert record['processes'] == {'model node': 0, 'rig driver': -9, 'recorder': 0}
    assert 'Traceback' not in (out / 'logs' / 'model_node.log').read_text()

    # the bag is closed (metadata.yaml) and readable by a strict reader, up to the fault
    assert (out / 'bag' / 'metadata.yaml').is_file()
    bag = bagio.read_bag(out / 'bag')
    recorded = [msg.data for _, msg in bag[contract.ROTATION_COMMAND]]
    # every command up to the fault, in order: a prefix of the protocol's inputs (the
    # runner waits for the recorder, not for this test's subscription, which may have
    # matched after the first commands)
    assert len(recorded) >= killed and recorded == protocol_inputs(10, 2)[:len(recorded)]
    assert is_sublist([msg.data for msg in commands], recorded)
    # experiment.json carries what the recording received and missed, as the bag says
    assert record['recording'] == bagio.recording(out / 'bag')
    assert record['recording'][contract.ROTATION_COMMAND] == {'received': len(recorded), 'lost': 0}
    assert len(bag[contract.RIG_JOINT_STATES]) > 10
    # the model's predictions are in the bag too, nothing missing between them (latest
    # wins: a fast runner's commands may supersede each other, so not one per command)
    assert len(bag[contract.MODEL_DISTAL_TWIST]) >= 1
    assert record['recording'][contract.MODEL_DISTAL_TWIST]['lost'] == 0
    print(f'experiment: rig driver killed after {killed} commands; runner stopped after '
          f'{record["steps_done"]} of {total_steps} steps; bag holds {len(recorded)} commands')


def test_experiment_without_bringup_reports_silent_rig_and_stops(start_process, ros_client,
                                                                 tmp_path):
    """--no-bringup (the nodes are the user's): a dead driver is noticed by its silence."""
    out = tmp_path / 'run'
    model = start_process(*MODEL_ARGS)
    rig = start_process(*RIG)
    commands = ros_client.collect(Float64, contract.ROTATION_COMMAND, contract.COMMAND_QOS)
    proc = start_process('-m', 'ctr_rig_driver.experiment', '--config', str(CONFIG),
                         '--progress', 'off', '--no-analyze', '--no-bringup', '--step', '10',
                         '--repetitions', '3', '--settle-timeout', '0.5', '--output', str(out))
    assert ros_client.wait_for(lambda: len(commands) >= 5 or not proc.alive(), 60.0), \
        proc.stop()
    assert proc.alive(), (proc.stop(), proc.stderr)
    assert rig.stop(signal.SIGKILL) == -signal.SIGKILL
    proc.wait_exit(30.0)
    status = proc.stop()
    assert status == 1, (status, proc.stderr)
    assert f'no rig joint states on {contract.RIG_JOINT_STATES}' in proc.stderr, proc.stderr
    assert (out / 'bag' / 'metadata.yaml').is_file()
    bag = bagio.read_bag(out / 'bag')
    recorded = [m.data for _, m in bag[contract.ROTATION_COMMAND]]
    assert len(recorded) >= 5 and recorded == protocol_inputs(10, 3)[:len(recorded)]
    assert is_sublist([m.data for m in commands], recorded)
    assert model.alive()                               # the user's model node is untouched
    predict_with_retry(ModelHarness(ros_client, model).wait_ready(), 0.7, 0.0, timeout=5.0)


# --- the recorder ---------------------------------------------------------------------------


def test_recorder_sigkill_several_topics_loses_only_the_last_flush_period(
        start_process, ros_client, tmp_path):
    out = tmp_path / 'bag'
    recorder = start_process('-m', 'ctr_rig_driver.nodes.recorder', '--ros-args', '-p',
                             f'output:={out}', '-p', 'status_period:=0.0')   # default flush
    qos = QoSProfile(depth=1000)
    topics = ['/ctr/soak/a', '/ctr/soak/b', '/ctr/soak/c']
    pubs = [ros_client.node.create_publisher(Float64, t, qos) for t in topics]
    assert ros_client.wait_for(lambda: all(p.get_subscription_count() for p in pubs)
                               or not recorder.alive(), 15.0), recorder.stderr

    def burst(first, n, rate):
        start = time.monotonic()
        for i in range(first, first + n):
            for p in pubs:
                p.publish(Float64(data=float(i)))
            delay = start + (i - first + 1) / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)

    first, more, rate = 500, 300, 1000.0
    burst(0, first, rate)
    assert all(p.wait_for_all_acked(Duration(seconds=5.0)) for p in pubs)
    assert wait_for(lambda: all(len(bagio.scan_mcap(out).messages.get(t, [])) >= first
                                for t in topics), 5.0, interval=0.05)   # flushed
    burst(first, more, rate)
    assert recorder.stop(signal.SIGKILL) == -signal.SIGKILL

    scan = bagio.scan_mcap(out)
    assert not scan.complete and not (out / 'metadata.yaml').exists()
    messages = bagio.read_mcap_tolerant(out)
    lost = {}
    for t in topics:
        values = np.array([m.data for _, m in messages[t]])
        np.testing.assert_array_equal(values, np.arange(len(values)))   # gap-free prefix
        assert len(values) >= first, (t, len(values))                    # flushed: kept
        lost[t] = first + more - len(values)
        # the promise: at most the last 0.25 s (one default flush period and what was
        # still queued in DDS/rclpy)
        assert lost[t] <= SIGKILL_LOSS_S * rate, lost
    print(f'recorder SIGKILL (default flush_period, 3 topics at 1 kHz): lost {lost}, '
          f'{scan.unread_bytes} B unread tail')


def test_experiment_resumes_after_a_dead_rig_driver_when_asked(start_process, ros_client, tmp_path):
    """--on-fault resume: the runner says what happened, restarts the driver and finishes."""
    out = tmp_path / 'run'
    commands = ros_client.collect(Float64, contract.ROTATION_COMMAND, contract.COMMAND_QOS)
    proc = start_process('-m', 'ctr_rig_driver.experiment', '--config', str(CONFIG),
                         '--progress', 'off', '--no-analyze', '--step', '10',
                         '--repetitions', '1', '--output', str(out), '--on-fault', 'resume',
                         '--plant-param', 'hysteresis_width=0', '--plant-param',
                         'friction_noise=0')
    rig_pid = child_pid(proc.proc.pid, 'ctr_rig_driver.nodes.rig_driver')
    assert ros_client.wait_for(lambda: len(commands) >= 10 or not proc.alive(), 60.0)
    assert proc.alive(), proc.stop()
    os.kill(rig_pid, signal.SIGKILL)
    proc.wait_exit(120.0)
    status = proc.stop()
    assert status == 0, (status, proc.stdout, proc.stderr)
    assert 'experiment: fault: rig driver exited with status -9' in proc.stderr, proc.stderr
    assert 'restarting it and resuming at that step (--on-fault resume)' in proc.stderr
    assert 'experiment: resumed at step' in proc.stderr
    assert 'Traceback' not in proc.stdout + proc.stderr
    record = json.loads((out / 'experiment.json').read_text())
    total_steps = 2 * 36 + 1
    assert record['steps_done'] == total_steps
    assert len(record['faults']) == 1 and record['faults'][0]['action'] == 'resumed'
    assert record['faults'][0]['process'] == 'rig driver'
    assert record['processes'] == {'model node': 0, 'rig driver': 0, 'recorder': 0}
    bag = bagio.read_bag(out / 'bag')
    recorded = [m.data for _, m in bag[contract.ROTATION_COMMAND]]
    # every input of the protocol was commanded; the faulted step twice, and 0 once more
    # (the restarted rig is reset at 0, the model's history with it there)
    assert sorted(set(recorded)) == sorted(set(protocol_inputs(10, 1)))
    assert len(recorded) in (total_steps + 1, total_steps + 2)
    reset = record['resets'][-1]
    assert reset['why'] == 'the rig driver restarted (fresh hysteresis)'
    assert reset['rig'].startswith('plant reset: rotation 0 rad') and reset['origin_deg'] == 0.0


def test_runner_killed_takes_its_nodes_with_it(start_process, ros_client, tmp_path):
    """A SIGKILL of the runner leaves no node running (children get SIGTERM from the kernel)."""
    commands = ros_client.collect(Float64, contract.ROTATION_COMMAND, contract.COMMAND_QOS)
    proc = start_process('-m', 'ctr_rig_driver.experiment', '--config', str(CONFIG),
                         '--progress', 'off', '--no-analyze', '--step', '10',
                         '--output', str(tmp_path / 'run'))
    children = [child_pid(proc.proc.pid, m) for m in
                ('ctr_model.node.model_node', 'ctr_rig_driver.nodes.rig_driver',
                 'ctr_rig_driver.nodes.recorder')]
    assert ros_client.wait_for(lambda: len(commands) >= 3 or not proc.alive(), 60.0)   # running
    proc.stop(signal.SIGKILL)
    def running():
        return [pid for pid in children if Path(f'/proc/{pid}').exists() and 'Z' not in _state(pid)]
    wait_for(lambda: not running(), 20.0, interval=0.1)
    assert not running()
    # the recorder closed its bag on the SIGTERM
    assert (tmp_path / 'run' / 'bag' / 'metadata.yaml').is_file(), \
        (tmp_path / 'run' / 'logs' / 'recorder.log').read_text()[-2000:]


def _state(pid: int) -> str:
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except OSError:
        return 'Z'


def test_experiment_without_bringup_waits_for_a_restarted_rig_when_asked(start_process, ros_client,
                                                                          tmp_path):
    out = tmp_path / 'run'
    start_process(*MODEL_ARGS)
    rig = start_process(*RIG)
    commands = ros_client.collect(Float64, contract.ROTATION_COMMAND, contract.COMMAND_QOS)
    proc = start_process('-m', 'ctr_rig_driver.experiment', '--config', str(CONFIG),
                         '--progress', 'off', '--no-analyze', '--no-bringup', '--step', '30',
                         '--repetitions', '1', '--settle-timeout', '0.5', '--output', str(out),
                         '--on-fault', 'resume', '--fault-timeout', '60',
                         # long enough that the kill falls inside the protocol, however late
                         # this test's subscription matched the runner's commands
                         '--dwell', '0.25')
    assert ros_client.wait_for(lambda: len(commands) >= 4 or not proc.alive(), 60.0), proc.stop()
    assert rig.stop(signal.SIGKILL) == -signal.SIGKILL
    assert ros_client.wait_for(lambda: 'waiting up to 60 s for the rig to come back' in
                               _read_stderr_so_far(proc), 30.0)
    start_process(*RIG)                                  # the lab restarts the driver
    proc.wait_exit(120.0)
    assert proc.stop() == 0, proc.stderr
    assert 'experiment: resumed at step' in proc.stderr
    record = json.loads((out / 'experiment.json').read_text())
    assert record['steps_done'] == 2 * 12 + 1
    assert [f['action'] for f in record['faults']] == ['resumed']
    assert record['faults'][0]['process'] is None


def _read_stderr_so_far(node) -> str:
    """What a running process has written to stderr so far (non-blocking)."""
    import fcntl
    stream = node.proc.stderr
    flags = fcntl.fcntl(stream, fcntl.F_GETFL)
    fcntl.fcntl(stream, fcntl.F_SETFL, flags | os.O_NONBLOCK)
    try:
        chunk = stream.read()
    except (BlockingIOError, TypeError):
        chunk = None
    finally:
        fcntl.fcntl(stream, fcntl.F_SETFL, flags)
    if chunk:
        node.stderr += chunk
    return node.stderr
