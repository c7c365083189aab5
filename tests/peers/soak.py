#!/usr/bin/env python3
"""The soak run behind `tests/soak` (see there). Runs inside a network namespace with only `lo`."""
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
BAG = os.path.join(ROOT, '..', 'shared', 'data', 'pandaset-002')
TOPIC = '/pandar64/points'
RSS_PERIOD_S = 10
# RSS at the end must lie within this fraction of the sample at FLAT_FROM_S.
FLAT_TOLERANCE = 0.10
FLAT_FROM_S = 300


def rss_mib(pid):
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    return None


def summary_counts(log):
    line = next((l for l in log.splitlines() if 'shutting down:' in l), '')
    return {k: int(v) for k, v in re.findall(r' ([a-z_]+)=(\d+)', line)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--minutes', type=float, default=60.0)
    ap.add_argument('--out', default=os.path.join(ROOT, 'out', 'soak'))
    args = ap.parse_args()
    with open('/proc/net/dev') as f:
        interfaces = [l.split(':')[0].strip() for l in f.readlines()[2:]]
    assert interfaces == ['lo'], f'only loopback, got {interfaces}'
    os.makedirs(args.out, exist_ok=True)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', RUST_LOG='info,rustdds=error,ros2_client=warn')
    duration = args.minutes * 60.0
    py = sys.executable
    listener = subprocess.Popen(
        [py, os.path.join(ROOT, 'tests', 'peers', 'dds_peer.py'), 'listen', '--meta-only', '/points_out',
         '--best-effort', '--diagnostics', '--duration', str(duration + 60), '--idle', '5'],
        stdout=subprocess.PIPE, stderr=open(os.path.join(args.out, 'listener.log'), 'w'), env=env, text=True)
    assert json.loads(listener.stdout.readline()).get('ready')
    node_log = open(os.path.join(args.out, 'node.log'), 'w')
    node = subprocess.Popen(
        [BIN, 'node', '--ros-args', '-r', f'points_in:={TOPIC}', '--params-file',
         os.path.join(ROOT, 'config', 'realtime.yaml'), '-p', 'use_sim_time:=true'],
        stderr=node_log, env=env)
    play = subprocess.Popen([BIN, 'play', BAG, '--topics', TOPIC, '--clock', '--loop', '--delay', '5'],
                            stderr=open(os.path.join(args.out, 'play.log'), 'w'), env=env)
    start = time.monotonic()
    samples = []
    with open(os.path.join(args.out, 'rss.csv'), 'w') as csv:
        csv.write('seconds,rss_mib\n')
        while time.monotonic() - start < duration:
            time.sleep(RSS_PERIOD_S - (time.monotonic() - start) % RSS_PERIOD_S)
            assert node.poll() is None, 'the node died'
            t, rss = time.monotonic() - start, rss_mib(node.pid)
            samples.append((t, rss))
            csv.write(f'{t:.0f},{rss:.1f}\n')
            csv.flush()
    play.send_signal(signal.SIGINT)
    play.wait(timeout=30)
    time.sleep(3)
    node.send_signal(signal.SIGINT)
    node_status = node.wait(timeout=30)
    node_log.close()
    result = json.loads(listener.stdout.readline())
    listener.wait(timeout=30)

    counts = summary_counts(open(os.path.join(args.out, 'node.log')).read())
    received = len(result['clouds']['/points_out'])
    published = counts.get('synthetic_published', 0) + counts.get('originals_published', 0)
    levels = {}
    for d in result['diagnostics']:
        for s in d['status']:
            levels[s['level']] = levels.get(s['level'], 0) + 1
    errors = [s['message'] for d in result['diagnostics'] for s in d['status'] if s['level'] >= 2]
    at_flat = min(samples, key=lambda s: abs(s[0] - FLAT_FROM_S))[1] if samples else None
    last = samples[-1][1] if samples else None
    n, resets = counts.get('sweeps_in', 0), counts.get('window_resets', 0)
    windows = counts.get('windows_fitted', 0) + counts.get('windows_skipped', 0) + counts.get('fits_failed', 0)
    checks = {
        'node exited 0': node_status == 0,
        f'RSS at the end within {FLAT_TOLERANCE:.0%} of RSS at {FLAT_FROM_S} s':
            at_flat is not None and abs(last - at_flat) <= FLAT_TOLERANCE * at_flat,
        'every window fitted or counted as skipped': windows + 3 <= n and windows + 3 * (resets + 1) >= n,
        'no ERROR in /diagnostics': not errors,
        'every sweep reached the engine or was counted':
            counts.get('sweeps_in', 0) + counts.get('queue_dropped', 0) == counts.get('clouds_received', -1),
        'the subscriber received what was published (best effort: at least 99 %)': received >= 0.99 * published,
    }
    summary = {
        'minutes': args.minutes, 'rss_mib_first': samples[0][1] if samples else None, 'rss_mib_at_5_min': at_flat,
        'rss_mib_last': last, 'rss_mib_max': max(s[1] for s in samples) if samples else None,
        'node_counts': counts, 'received': received, 'published': published, 'diagnostic_levels': levels,
        'errors': errors[:5], 'checks': checks,
    }
    with open(os.path.join(args.out, 'summary.json'), 'w') as f:
        json.dump(summary, f, indent=1)
    print(json.dumps(summary, indent=1))
    sys.exit(0 if all(checks.values()) else 1)


if __name__ == '__main__':
    main()
