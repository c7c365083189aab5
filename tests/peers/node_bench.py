#!/usr/bin/env python3
"""The node benchmark behind `tests/node_bench` (see there). Runs inside a network namespace with only `lo`."""
import argparse
import json
import os
import re
import signal
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.path.join(ROOT, 'target', 'release', 'lidar_upsampler')
DATA = os.path.join(ROOT, '..', 'shared', 'data')
BAGS = {'pandaset': ('pandaset-002', '/pandar64/points'), 'kitti360': ('kitti360-3000', '/velodyne_points')}
TRIGGER = '/camera/image_raw'


def summary(log, topic, several):
    """The node's shutdown line for the input `topic`: its counts and CPU figures."""
    needle = f'shutting down: input={topic} ' if several else 'shutting down:'
    line = next((l for l in log.splitlines() if needle in l), '')
    return {k: float(v) for k, v in re.findall(r' ([a-z_0-9]+)=([0-9.]+)', line)}


def bag_stamps(bag, topic):
    """Every header stamp of `topic` in `bag` (ns), with rosbags."""
    from pathlib import Path
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        stamps = set()
        for c, _, raw in reader.messages(connections=conns):
            stamp = reader.deserialize(raw, c.msgtype).header.stamp
            stamps.add(stamp.sec * 10**9 + stamp.nanosec)
        return stamps


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--config', default=os.path.join(ROOT, 'config', 'realtime.yaml'))
    ap.add_argument('--inputs', nargs='+', default=['pandaset'], choices=sorted(BAGS))
    ap.add_argument('--seconds', type=float, default=40.0)
    ap.add_argument('--out', default=os.path.join(ROOT, 'out', 'node_bench'))
    ap.add_argument('--forecast', action='store_true',
                    help='interval forecast, answering a Cyclone camera peer that sends two triggers per sweep (30 Hz)')
    args = ap.parse_args()
    assert not (args.forecast and len(args.inputs) > 1), '--forecast takes one input'
    with open('/proc/net/dev') as f:
        interfaces = [l.split(':')[0].strip() for l in f.readlines()[2:]]
    assert interfaces == ['lo'], f'only loopback, got {interfaces}'
    os.makedirs(args.out, exist_ok=True)
    env = dict(os.environ, RUST_LOG='info,rustdds=error,ros2_client=warn')
    inputs = [(os.path.join(DATA, BAGS[name][0]), BAGS[name][1]) for name in args.inputs]
    several = len(inputs) > 1
    outputs = [f'{topic}/upsampled' for _, topic in inputs] if several else ['/points_out']
    py = sys.executable
    peer = [py, os.path.join(ROOT, 'tests', 'peers', 'dds_peer.py')]
    if args.forecast:
        peer += ['camera', '--points-in', inputs[0][1], '--points-out', outputs[0], '--trigger', TRIGGER]
    else:
        peer += ['listen', '--meta-only', *outputs, '--best-effort']
    listener = subprocess.Popen(
        peer + ['--duration', str(args.seconds + 60), '--idle', '5'],
        stdout=subprocess.PIPE, stderr=open(os.path.join(args.out, 'listener.log'), 'w'), env=env, text=True)
    assert json.loads(listener.stdout.readline()).get('ready')
    node_args = [BIN, 'node', '--ros-args', '--params-file', args.config]
    if args.forecast:
        node_args += ['-p', 'interval:=forecast', '-p', 'publish_originals:=false', '-p', f'trigger_topic:={TRIGGER}',
                      '-p', 'trigger_type:=Image']
    if several:
        node_args += ['-p', 'inputs:=[' + ', '.join(t for _, t in inputs) + ']']
    else:
        node_args += ['-r', f'points_in:={inputs[0][1]}']
    node_log = open(os.path.join(args.out, 'node.log'), 'w')
    node = subprocess.Popen(node_args, stderr=node_log, env=env)
    players = [subprocess.Popen([BIN, 'play', bag, '--topics', topic, '--loop', '--delay', '5'],
                                stderr=open(os.path.join(args.out, f'play{i}.log'), 'w'), env=env)
               for i, (bag, topic) in enumerate(inputs)]
    time.sleep(5 + args.seconds)
    for play in players:
        play.send_signal(signal.SIGINT)
        play.wait(timeout=30)
    time.sleep(2)
    node.send_signal(signal.SIGINT)
    node_status = node.wait(timeout=30)
    node_log.close()
    received = json.loads(listener.stdout.readline())
    listener.wait(timeout=30)

    log = open(os.path.join(args.out, 'node.log')).read()
    report = {'config': os.path.relpath(args.config, ROOT), 'seconds': args.seconds, 'node_exit': node_status,
              'forecast': args.forecast, 'inputs': {}}
    for (bag, topic), output in zip(inputs, outputs):
        counts = summary(log, topic, several)
        real = bag_stamps(bag, topic)
        clouds = received['clouds'].get(output, [])
        synthetic = sum(1 for c in clouds if c['stamp_ns'] not in real)
        windows = counts.get('windows_fitted', 0) + counts.get('windows_skipped', 0)
        report['inputs'][topic] = {
            'clouds_received': counts.get('clouds_received'),
            'windows_fitted': counts.get('windows_fitted'),
            'windows_skipped': counts.get('windows_skipped'),
            'fitted_share': counts.get('windows_fitted', 0) / windows if windows else None,
            'synthetic_published': counts.get('synthetic_published'),
            'synthetic_received': synthetic,
            # One synthetic sweep per window is what the schedule asks for at factor 2.
            'synthetic_received_share': synthetic / windows if windows else None,
            'decode_cpu_ms_per_cloud': counts.get('decode_cpu_ms_per_cloud'),
            'engine_cpu_ms_per_window': counts.get('engine_cpu_ms_per_window'),
            'publish_cpu_ms_per_output': counts.get('publish_cpu_ms_per_output'),
            'process_cpu_ms_per_cloud': counts.get('process_cpu_ms_per_cloud'),
        }
        if args.forecast:
            # Every output answers a trigger; the node's latency is from a trigger's arrival to its publication.
            asked = set(received['triggers'])
            report['inputs'][topic].update({
                'triggers_sent': len(received['triggers']),
                'triggers_answered': counts.get('triggers_answered'),
                'triggers_dropped': counts.get('triggers_dropped'),
                'answers_received': sum(1 for c in clouds if c['stamp_ns'] in asked),
                'trigger_latency_ms_p50': counts.get('trigger_latency_ms_p50'),
            })
    with open(os.path.join(args.out, 'report.json'), 'w') as f:
        json.dump(report, f, indent=1)
    print(json.dumps(report, indent=1))
    sys.exit(0 if node_status == 0 else 1)


if __name__ == '__main__':
    main()
