"""One piped run of ``experiment --manual``, shared by the tests that only read its outputs
(tests/test_manual.py, tests/test_foxglove.py): the runner, the model node and the
recorder in their own processes, nine readings, a bad line and a ``u`` on standard input,
and a MarkerArray from the test's own node on a topic the recorder takes as well, so the
bag holds markers whatever the model node publishes.
"""
from __future__ import annotations

import math
import subprocess
import sys

from worktree import CONFIG, ROOT, claim_domain, node_env

MARKER_TOPIC = '/ctr/test/markers'
TIMEOUT = 120.0

# The inputs of --step 90 --repetitions 1: 0 90 180 270 360 270 180 90 0.
LINES = ['0', '62', 'abc', '175', 'u', '180', '298', '0', '289', '172', '55', '356']
TYPED = [0.0, 62.0, 175.0, 180.0, 298.0, 0.0, 289.0, 172.0, 55.0, 356.0]   # in the bag, in order
READINGS = [0.0, 62.0, 180.0, 298.0, 360.0, 289.0, 172.0, 55.0, -4.0]     # per step, unwrapped
REFUSED = ("experiment: step 3/9: 'abc' is not a disk reading (degrees 0 to 360, u: the "
           'previous step again, q: stop)')

_cache: dict = {}


def marker_arrays():
    """A MarkerArray with a body (triangle list), a cylinder, an arrow and a text, and one
    that deletes them all: the kinds a tube display sends.
    """
    from geometry_msgs.msg import Point
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker, MarkerArray

    def marker(kind, ident, **fields):
        m = Marker(type=kind, id=ident, ns='test', action=Marker.ADD, **fields)
        m.header.frame_id = 'ctr_base'
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 0.0026
        m.color = ColorRGBA(r=0.5, g=0.6, b=0.7, a=1.0)
        return m

    ring = [Point(x=0.0013 * math.cos(a), y=0.0013 * math.sin(a), z=z)
            for z in (0.0, 0.01) for a in (0.0, 2.1, 4.2)]
    body = marker(Marker.TRIANGLE_LIST, 0, points=[ring[i] for i in (0, 1, 3, 1, 4, 3)])
    text = marker(Marker.TEXT_VIEW_FACING, 3, text='twist 66.4 deg')
    first = MarkerArray(markers=[body, marker(Marker.CYLINDER, 1), marker(Marker.ARROW, 2), text])
    return [first, MarkerArray(markers=[Marker(action=Marker.DELETEALL)])]


def piped_manual_run(tmp_root) -> dict:
    """Run once per session; returns output folder, process result, markers sent."""
    if 'run' in _cache:
        return _cache['run']
    from conftest import RosClient
    from visualization_msgs.msg import MarkerArray

    out = tmp_root / 'manual'
    with claim_domain() as domain:
        client = RosClient(domain, name='marker_source')
        try:
            pub = client.node.create_publisher(MarkerArray, MARKER_TOPIC, 10)
            env = node_env(ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
            proc = subprocess.Popen(
                [sys.executable, '-m', 'ctr_rig_driver.experiment', '--config', str(CONFIG),
                 '--manual', '--step', '90', '--repetitions', '1', '--output', str(out)],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                text=True, env=env, cwd=ROOT)
            # the readings wait on standard input until the markers are in the recorder's hands
            recorded = client.wait_for(lambda: pub.get_subscription_count() > 0
                                       or proc.poll() is not None, timeout=60)
            sent = marker_arrays() if recorded and proc.poll() is None else []
            for msg in sent:
                pub.publish(msg)
            try:
                stdout, stderr = proc.communicate('\n'.join(LINES) + '\n', timeout=TIMEOUT)
            except subprocess.TimeoutExpired:
                proc.kill()
                stdout, stderr = proc.communicate()
        finally:
            client.close()
    _cache['run'] = {'out': out, 'status': proc.returncode, 'stdout': stdout,
                     'stderr': stderr, 'markers_sent': len(sent)}
    return _cache['run']
