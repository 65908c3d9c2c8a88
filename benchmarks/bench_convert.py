"""Cost of one model output: field-by-field message building + serialization vs the encoders.

Run: AMENT_PREFIX_PATH=.venv .venv/bin/python benchmarks/bench_convert.py [--samples 101]
Prints median microseconds per call and the ratio. The field-by-field column is what a
node pays for ``publisher.publish(msg)``: build the message (rclpy setters check types)
and serialize it; the encoder column is the bytes ``publisher.publish(data)`` sends as is.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path as FsPath

import numpy as np

sys.path.insert(0, str(FsPath(__file__).resolve().parents[1] / 'tests'))
import worktree  # noqa: E402,F401  (tests/worktree.py: the working tree's packages first)

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import Pose, PoseArray, PoseStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from ctr_msgs_py import contract, convert  # noqa: E402


def _pose(p, q) -> Pose:
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = float(p[0]), float(p[1]), float(p[2])
    pose.orientation.x, pose.orientation.y = float(q[0]), float(q[1])
    pose.orientation.z, pose.orientation.w = float(q[2]), float(q[3])
    return pose


def fields_path_and_frames(sec, nsec, frame, positions, quaternions) -> tuple[bytes, bytes]:
    stamp = Time(sec=sec, nanosec=nsec)
    path = Path()
    path.header.stamp, path.header.frame_id = stamp, frame
    frames = PoseArray()
    frames.header.stamp, frames.header.frame_id = stamp, frame
    for p, q in zip(positions.tolist(), quaternions.tolist()):
        stamped = PoseStamped()
        stamped.header.stamp, stamped.header.frame_id = stamp, frame
        stamped.pose = _pose(p, q)
        path.poses.append(stamped)
        frames.poses.append(_pose(p, q))
    return serialize_message(path), serialize_message(frames)


def encoded_path_and_frames(sec, nsec, frame, positions, quaternions) -> tuple[bytes, bytes]:
    return (convert.encode_path(sec, nsec, frame, positions, quaternions),
            convert.encode_pose_array(sec, nsec, frame, positions, quaternions))


def fields_joint_state(sec, nsec, values) -> bytes:
    msg = JointState()
    msg.header.stamp = Time(sec=sec, nanosec=nsec)
    msg.name = list(contract.JOINT_NAMES)
    msg.position = [float(v) for v in values]
    return serialize_message(msg)


def median_us(fn, *args, repeat: int) -> float:
    fn(*args)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn(*args)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--samples', type=int, default=101, help='poses per centerline')
    parser.add_argument('--repeat', type=int, default=200)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    positions = rng.normal(size=(args.samples, 3))
    quaternions = rng.normal(size=(args.samples, 4))
    cases = [
        (f'Path + PoseArray, {args.samples} poses', fields_path_and_frames,
         encoded_path_and_frames, (1, 2, contract.DEFAULT_FRAME_ID, positions, quaternions)),
        ('JointState, 2 joints', fields_joint_state,
         lambda s, n, v: convert.encode_joint_state(s, n, contract.JOINT_NAMES, v),
         (1, 2, np.array([1.0, 0.01]))),
        ('Float64', lambda v: serialize_message(Float64(data=v)), convert.encode_float64, (0.5,)),
    ]
    print('| message | field by field + serialize, us | encoder, us | ratio |')
    print('|---|---|---|---|')
    for name, slow, fast, call_args in cases:
        a = median_us(slow, *call_args, repeat=args.repeat)
        b = median_us(fast, *call_args, repeat=args.repeat)
        print(f'| {name} | {a:.1f} | {b:.1f} | {a / b:.0f}x |')


if __name__ == '__main__':
    main()
