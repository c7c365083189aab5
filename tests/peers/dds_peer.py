#!/usr/bin/env python3
"""Real, independent ROS 2 peers for the node's integration tests, on Eclipse Cyclone DDS (PyPI `cyclonedds`).

ROS 2 message types are declared as IDL structs with the DDS names ROS 2 uses (`sensor_msgs::msg::dds_::
PointCloud2_`, …), XCDR1 (`use_cdrv0_representation`), topics `rt/<name>`, services `rq/<node>/<srv>Request` and
`rr/<node>/<srv>Reply`. Discovery is loopback only (CYCLONEDDS_URI below). Every mode prints one JSON object.

Modes:
  listen    record clouds (data to files), triggers/diagnostics/rosout until a duration or an idle timeout
  scenario  the node-behaviour scenario: /clock, clouds interleaved with malformed ones of every kind, camera
            triggers, triggers with absurd stamps (a participant of their own), runtime parameter changes good
            and bad (another participant), all from Cyclone; records what the node sends back
  camera    a camera synchronised with the LiDAR: for every input cloud (stamp s) a trigger image stamped
            s + k/rate for k = 1 … per_sweep, each sent k/rate after the cloud arrived (as a camera frame arrives
            once taken); records the node's output (best effort, or reliable with --reliable) until `idle` s
            after the last input cloud with every trigger sent, and `tail` s more
  params    a parameter client as `ros2 param` is one, in either service mapping (--mapping): `cyclone` is
            rmw_cyclonedds's wire form (a {uint64 guid; int64 seq} header before the request, the reply only
            taken when it echoes the header), `enhanced` rmw_fastrtps's (the bare request); lists, gets,
            describes and sets parameters while clouds stream in, and records the output's stamps
"""
import argparse
import json
import os
import sys
import threading
import time
import types
from dataclasses import dataclass, field

LOOPBACK = (
    '<CycloneDDS><Domain Id="any"><General><Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>'
    '<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>'
    '<MaxAutoParticipantIndex>20</MaxAutoParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers></Discovery>'
    # 1.9 MB clouds arrive as bursts of fragments: a receive buffer smaller than a few clouds drops them.
    '<Internal><SocketReceiveBufferSize min="4MB"/></Internal>'
    '</Domain></CycloneDDS>'
)
os.environ['CYCLONEDDS_URI'] = LOOPBACK

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl._machinery import BytesMachine  # noqa: E402
from cyclonedds.idl.types import float64, int32, int64, sequence, uint8, uint32, uint64  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402


@dataclass
class Time(IdlStruct, typename='builtin_interfaces::msg::dds_::Time_'):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename='std_msgs::msg::dds_::Header_'):
    stamp: Time
    frame_id: str


@dataclass
class PointField(IdlStruct, typename='sensor_msgs::msg::dds_::PointField_'):
    name: str
    offset: uint32
    datatype: uint8
    count: uint32


@dataclass
class PointCloud2(IdlStruct, typename='sensor_msgs::msg::dds_::PointCloud2_'):
    header: Header
    height: uint32
    width: uint32
    fields: sequence[PointField]
    is_bigendian: bool
    point_step: uint32
    row_step: uint32
    data: sequence[uint8]
    is_dense: bool


@dataclass
class TruncatedCloud(IdlStruct, typename='sensor_msgs::msg::dds_::PointCloud2_'):
    """A sample that claims to be a PointCloud2 but ends after the header: undecodable as one."""
    header: Header


@dataclass
class Image(IdlStruct, typename='sensor_msgs::msg::dds_::Image_'):
    header: Header
    height: uint32
    width: uint32
    encoding: str
    is_bigendian: uint8
    step: uint32
    data: sequence[uint8]


@dataclass
class Clock(IdlStruct, typename='rosgraph_msgs::msg::dds_::Clock_'):
    clock: Time


@dataclass
class KeyValue(IdlStruct, typename='diagnostic_msgs::msg::dds_::KeyValue_'):
    key: str
    value: str


@dataclass
class DiagnosticStatus(IdlStruct, typename='diagnostic_msgs::msg::dds_::DiagnosticStatus_'):
    level: uint8
    name: str
    message: str
    hardware_id: str
    values: sequence[KeyValue]


@dataclass
class DiagnosticArray(IdlStruct, typename='diagnostic_msgs::msg::dds_::DiagnosticArray_'):
    header: Header
    status: sequence[DiagnosticStatus]


@dataclass
class Log(IdlStruct, typename='rcl_interfaces::msg::dds_::Log_'):
    stamp: Time
    level: uint8
    name: str
    msg: str
    file: str
    function: str
    line: uint32


@dataclass
class ParameterValue(IdlStruct, typename='rcl_interfaces::msg::dds_::ParameterValue_'):
    type: uint8
    bool_value: bool
    integer_value: int64
    double_value: float64
    string_value: str
    byte_array_value: sequence[uint8]
    bool_array_value: sequence[bool]
    integer_array_value: sequence[int64]
    double_array_value: sequence[float64]
    string_array_value: sequence[str]


@dataclass
class Parameter(IdlStruct, typename='rcl_interfaces::msg::dds_::Parameter_'):
    name: str
    value: ParameterValue


@dataclass
class SetParametersRequest(IdlStruct, typename='rcl_interfaces::srv::dds_::SetParameters_Request_'):
    parameters: sequence[Parameter]


@dataclass
class SetParametersResult(IdlStruct, typename='rcl_interfaces::msg::dds_::SetParametersResult_'):
    successful: bool
    reason: str


@dataclass
class SetParametersResponse(IdlStruct, typename='rcl_interfaces::srv::dds_::SetParameters_Response_'):
    results: sequence[SetParametersResult]


@dataclass
class FloatingPointRange(IdlStruct, typename='rcl_interfaces::msg::dds_::FloatingPointRange_'):
    from_value: float64
    to_value: float64
    step: float64


@dataclass
class IntegerRange(IdlStruct, typename='rcl_interfaces::msg::dds_::IntegerRange_'):
    from_value: int64
    to_value: int64
    step: uint64


@dataclass
class ParameterDescriptor(IdlStruct, typename='rcl_interfaces::msg::dds_::ParameterDescriptor_'):
    name: str
    type: uint8
    description: str
    additional_constraints: str
    read_only: bool
    dynamic_typing: bool
    floating_point_range: sequence[FloatingPointRange]
    integer_range: sequence[IntegerRange]


@dataclass
class ListParametersResult(IdlStruct, typename='rcl_interfaces::msg::dds_::ListParametersResult_'):
    names: sequence[str]
    prefixes: sequence[str]


def service_types(cyclone):
    """The request and reply structs of the parameter services in one mapping: rmw_cyclonedds puts
    `{uint64 guid; int64 seq}` before the members (same DDS type names), the enhanced mapping does not."""
    header = {'guid': uint64, 'seq': int64} if cyclone else {}

    def struct(name, typename, members):
        annotations = {**header, **members}
        cls = types.new_class(name, (IdlStruct,), {'typename': typename},
                              lambda ns: ns.update({'__annotations__': annotations}))
        return dataclass(cls)

    srv = 'rcl_interfaces::srv::dds_::'
    return {
        'list_parameters': (struct('ListReq', srv + 'ListParameters_Request_',
                                   {'prefixes': sequence[str], 'depth': uint64}),
                            struct('ListRep', srv + 'ListParameters_Response_', {'result': ListParametersResult})),
        'get_parameters': (struct('GetReq', srv + 'GetParameters_Request_', {'names': sequence[str]}),
                           struct('GetRep', srv + 'GetParameters_Response_', {'values': sequence[ParameterValue]})),
        'describe_parameters': (struct('DescReq', srv + 'DescribeParameters_Request_', {'names': sequence[str]}),
                                struct('DescRep', srv + 'DescribeParameters_Response_',
                                       {'descriptors': sequence[ParameterDescriptor]})),
        'set_parameters': (struct('SetReq', srv + 'SetParameters_Request_', {'parameters': sequence[Parameter]}),
                           struct('SetRep', srv + 'SetParameters_Response_',
                                  {'results': sequence[SetParametersResult]})),
    }


def raw_bytes(cls, member='data'):
    """Makes a `sequence<uint8>` member (de)serialise as one `bytes` block instead of a list of ints (100x
    faster for a 2 MB cloud; same wire form: uint32 length, then the bytes). A plain `bytes` annotation would
    do the same, but Cyclone cannot build its XTypes type object."""
    cls.__idl__.populate()
    for machine in (cls.__idl__.v1_machine, cls.__idl__.v2_machine):
        machine.members_machines[member] = BytesMachine()
    return cls


raw_bytes(PointCloud2)
raw_bytes(Image)

XCDR1 = Policy.DataRepresentation(use_cdrv0_representation=True)
SENSOR_QOS = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5), XCDR1)
RELIABLE_QOS = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(200), XCDR1)
CLOCK_QOS = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1), XCDR1)


def ns(t):
    return t.sec * 1_000_000_000 + t.nanosec


def time_of(ns_):
    return Time(sec=ns_ // 1_000_000_000, nanosec=ns_ % 1_000_000_000)


def now_ns():
    return time.time_ns()


class Participant:
    def __init__(self):
        self.dp = DomainParticipant(int(os.environ.get('ROS_DOMAIN_ID', '0') or 0))
        self.topics = {}

    def topic(self, name, ty, prefix='rt'):
        key = (name, ty.__name__)
        if key not in self.topics:
            self.topics[key] = Topic(self.dp, prefix + name, ty)
        return self.topics[key]

    def reader(self, name, ty, qos, prefix='rt'):
        return DataReader(self.dp, self.topic(name, ty, prefix), qos=qos)

    def writer(self, name, ty, qos, prefix='rt'):
        return DataWriter(self.dp, self.topic(name, ty, prefix), qos=qos)


def cloud_meta(msg, info):
    return {
        'stamp_ns': ns(msg.header.stamp),
        'frame_id': msg.header.frame_id,
        'height': msg.height,
        'width': msg.width,
        'fields': [[f.name, f.offset, f.datatype, f.count] for f in msg.fields],
        'is_bigendian': bool(msg.is_bigendian),
        'point_step': msg.point_step,
        'row_step': msg.row_step,
        'is_dense': bool(msg.is_dense),
        'data_len': len(msg.data),
        'source_ts_ns': int(info.source_timestamp),
        'recv_ns': now_ns(),
    }


def diag_json(msg):
    return {
        'stamp_ns': ns(msg.header.stamp),
        'recv_ns': now_ns(),
        'status': [
            {'level': s.level, 'name': s.name, 'message': s.message, 'hardware_id': s.hardware_id,
             'values': {kv.key: kv.value for kv in s.values}}
            for s in msg.status
        ],
    }


class Recorder:
    """Drains readers on a thread: clouds (optionally saving data), diagnostics, rosout."""

    def __init__(self, p, clouds=(), save_dir=None, meta_only=(), diagnostics=False, rosout=False, cloud_qos=None):
        self.readers = []
        self.lock = threading.Lock()
        self.clouds = {t: [] for t in list(clouds) + list(meta_only)}
        self.diagnostics = []
        self.rosout = []
        self.save_dir = save_dir
        self.saved = 0
        cloud_qos = cloud_qos or RELIABLE_QOS
        for t in clouds:
            self.readers.append(('cloud', t, True, p.reader(t, PointCloud2, cloud_qos)))
        for t in meta_only:
            self.readers.append(('cloud', t, False, p.reader(t, PointCloud2, cloud_qos)))
        if diagnostics:
            self.readers.append(('diag', '/diagnostics', False, p.reader('/diagnostics', DiagnosticArray, RELIABLE_QOS)))
        if rosout:
            self.readers.append(('rosout', '/rosout', False, p.reader('/rosout', Log, RELIABLE_QOS)))
        self.last_activity = time.monotonic()  # of clouds
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def matched(self, topic):
        for kind, t, _, r in self.readers:
            if t == topic:
                return r.get_subscription_matched_status().current_count
        return 0

    def run(self):
        while not self.stop.is_set():
            got = False
            for kind, topic, save, reader in self.readers:
                for sample in reader.take(N=20):
                    info = sample.sample_info
                    if not info.valid_data:
                        continue
                    got = got or kind == 'cloud'
                    with self.lock:
                        if kind == 'cloud':
                            meta = cloud_meta(sample, info)
                            if save and self.save_dir:
                                path = os.path.join(self.save_dir, f'cloud_{self.saved:04d}.bin')
                                with open(path, 'wb') as f:
                                    f.write(sample.data)
                                meta['file'] = path
                                self.saved += 1
                            self.clouds[topic].append(meta)
                        elif kind == 'diag':
                            self.diagnostics.append(diag_json(sample))
                        else:
                            self.rosout.append({'level': sample.level, 'name': sample.name, 'msg': sample.msg,
                                                'stamp_ns': ns(sample.stamp)})
            if got:
                self.last_activity = time.monotonic()
            time.sleep(0.002)

    def finish(self):
        self.stop.set()
        self.thread.join()
        return {'clouds': self.clouds, 'diagnostics': self.diagnostics, 'rosout': self.rosout}


def listen(args):
    p = Participant()
    rec = Recorder(p, clouds=args.clouds, save_dir=args.save_dir, meta_only=args.meta_only,
                   diagnostics=args.diagnostics, rosout=args.rosout,
                   cloud_qos=SENSOR_QOS if args.best_effort else RELIABLE_QOS)
    print(json.dumps({'ready': True}), flush=True)
    start = time.monotonic()
    saw_any = False
    while time.monotonic() - start < args.duration:
        time.sleep(0.05)
        with rec.lock:
            saw_any = saw_any or any(rec.clouds[t] for t in list(args.clouds) + list(args.meta_only))
        if saw_any and args.idle and time.monotonic() - rec.last_activity > args.idle:
            break
    print(json.dumps(rec.finish()), flush=True)


def xyzi_cloud(stamp_ns, frame, n, phase):
    import numpy as np
    rng = np.random.default_rng(int(phase * 1000) % 2**32)
    angle = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = 10.0 + rng.normal(0, 0.01, n)
    pts = np.zeros((n, 4), dtype='<f4')
    pts[:, 0] = r * np.cos(angle) + phase
    pts[:, 1] = r * np.sin(angle)
    pts[:, 2] = rng.normal(0, 0.5, n)
    pts[:, 3] = 100.0
    fields = [PointField(name=nm, offset=4 * i, datatype=7, count=1) for i, nm in enumerate('x y z intensity'.split())]
    data = pts.tobytes()
    return PointCloud2(header=Header(stamp=time_of(stamp_ns), frame_id=frame), height=1, width=n, fields=fields,
                       is_bigendian=False, point_step=16, row_step=16 * n, data=data, is_dense=True)


def malformed_clouds(stamp_ns, frame):
    """Clouds the node must refuse or drop, each with the kind its /diagnostics counts it under ('empty' for
    well-formed clouds without one usable point, which the engine drops)."""
    def cloud():
        return xyzi_cloud(stamp_ns, frame, 100, 0.0)
    short = cloud()
    short.data = short.data[:-7]                       # data shorter than row_step * height
    outside = cloud()
    outside.point_step = 8                             # z and intensity lie outside the 8-byte point
    outside.row_step = 800
    outside.data = outside.data[:800]
    no_x = cloud()
    no_x.fields = no_x.fields[1:]                      # no x field
    rows = cloud()
    rows.row_step = 100                                # row_step smaller than width * point_step
    datatype = cloud()
    datatype.fields[3] = PointField(name='intensity', offset=12, datatype=42, count=1)
    overflow = cloud()
    overflow.width, overflow.height = 65536, 65536     # width * height overflows 32 bits
    zero_step = cloud()
    zero_step.point_step = 0                           # every field lies past a zero point_step
    all_nan = cloud()
    import numpy as np
    all_nan.data = np.full(400, np.nan, dtype='<f4').tobytes()
    empty = cloud()
    empty.width, empty.row_step, empty.data = 0, 0, b''
    return [(short, 'data_length'), (outside, 'field_past_point_step'), (no_x, 'missing_coordinate'),
            (rows, 'row_step_too_small'), (datatype, 'unknown_datatype'), (overflow, 'size_overflow'),
            (zero_step, 'field_past_point_step'), (all_nan, 'empty'), (empty, 'empty')]


def camera_frame(stamp):
    return Image(header=Header(stamp=stamp, frame_id='camera'), height=1, width=1, encoding='mono8', is_bigendian=0,
                 step=1, data=b'\x00')


def absurd_triggers(stamp_ns):
    """Trigger stamps from no sane clock, with the /diagnostics counter each lands in."""
    return [(time_of(stamp_ns + 3600 * 1_000_000_000), 'triggers_out_of_span'),   # an hour ahead
            (Time(sec=2**31 - 1, nanosec=0), 'triggers_out_of_span'),           # 2038
            (Time(sec=stamp_ns // 1_000_000_000, nanosec=1_500_000_000), 'malformed_triggers')]


def scenario(args):
    """See the module doc. Prints what was sent and what came back."""
    p = Participant()
    node_fqn = args.node
    rec = Recorder(p, clouds=[args.points_out], diagnostics=True, rosout=True)
    clouds_w = p.writer(args.points_in, PointCloud2, RELIABLE_QOS)
    # A second participant for the undecodable samples: same topic, a different (truncated) struct.
    p_bad = Participant()
    bad_w = p_bad.writer(args.points_in, TruncatedCloud, RELIABLE_QOS)
    trig_w = p.writer(args.trigger, Image, SENSOR_QOS)
    # A third participant sends triggers with absurd stamps, a fourth sets parameters (good and bad ones).
    p_clock = Participant()
    absurd_w = p_clock.writer(args.trigger, Image, RELIABLE_QOS)
    clock_w = p.writer('/clock', Clock, CLOCK_QOS)
    p_params = Participant()
    req_w = p_params.writer(f'{node_fqn}/set_parametersRequest', SetParametersRequest, RELIABLE_QOS, prefix='rq')
    rep_r = p_params.reader(f'{node_fqn}/set_parametersReply', SetParametersResponse, RELIABLE_QOS, prefix='rr')

    sim0 = args.sim_start_ns
    wall0 = time.monotonic()

    def sim_now():
        return sim0 + int((time.monotonic() - wall0) * 1e9)

    stop_clock = threading.Event()

    def run_clock():
        while not stop_clock.is_set():
            clock_w.write(Clock(clock=time_of(sim_now())))
            time.sleep(0.01)

    threading.Thread(target=run_clock, daemon=True).start()

    # Wait until the node is discovered on every topic we need.
    deadline = time.monotonic() + 20
    def matched():
        return (clouds_w.get_publication_matched_status().current_count > 0
                and bad_w.get_publication_matched_status().current_count > 0
                and trig_w.get_publication_matched_status().current_count > 0
                and absurd_w.get_publication_matched_status().current_count > 0
                and req_w.get_publication_matched_status().current_count > 0
                and rep_r.get_subscription_matched_status().current_count > 0
                and rec.matched(args.points_out) > 0)
    while not matched():
        if time.monotonic() > deadline:
            print(json.dumps({'error': 'node not discovered'}), flush=True)
            return
        time.sleep(0.05)
    time.sleep(0.5)

    def set_param(name, ptype, **value):
        pv = ParameterValue(type=ptype, bool_value=value.get('b', False), integer_value=value.get('i', 0),
                            double_value=value.get('d', 0.0), string_value=value.get('s', ''), byte_array_value=[],
                            bool_array_value=[], integer_array_value=[], double_array_value=[], string_array_value=[])
        req_w.write(SetParametersRequest(parameters=[Parameter(name=name, value=pv)]))
        end = time.monotonic() + 5
        while time.monotonic() < end:
            for s in rep_r.take(N=10):
                if s.sample_info.valid_data:
                    return [{'successful': r.successful, 'reason': r.reason} for r in s.results]
            time.sleep(0.01)
        return None

    sweeps, triggers, malformed_sent, param_replies = [], [], 0, {}
    malformed_kinds, absurd_sent = {}, {}
    period = 0.1
    for i in range(args.sweeps):
        stamp = sim_now()
        clouds_w.write(xyzi_cloud(stamp, 'lidar', 2000, 0.05 * i))
        sweeps.append(stamp)
        if i % 4 == 2:
            for bad, kind in malformed_clouds(stamp + 1_000_000, 'lidar'):
                clouds_w.write(bad)
                malformed_kinds[kind] = malformed_kinds.get(kind, 0) + 1
                malformed_sent += kind != 'empty'
            bad_w.write(TruncatedCloud(header=Header(stamp=time_of(stamp + 2_000_000), frame_id='lidar')))
            late = xyzi_cloud(stamp + 3_000_000, 'lidar', 100, 0.0)
            late.header.stamp = Time(sec=stamp // 1_000_000_000, nanosec=2_000_000_000)
            clouds_w.write(late)                       # nanosec past a second: not a valid Time
            malformed_kinds['undecodable'] = malformed_kinds.get('undecodable', 0) + 2
            malformed_sent += 2
            for t, counter in absurd_triggers(stamp):
                absurd_w.write(camera_frame(t))
                absurd_sent[counter] = absurd_sent.get(counter, 0) + 1
        if i == args.sweeps // 2:
            param_replies['publish_originals'] = set_param('publish_originals', 1, b=True)
            param_replies['originals_on_at_ns'] = sim_now()
            param_replies['model'] = set_param('model', 4, s='nearest')
            param_replies['upsample_factor_bad'] = set_param('upsample_factor', 2, i=0)
            param_replies['output_rate_hz_bad'] = set_param('output_rate_hz', 3, d=-5.0)
            param_replies['upsample_factor_type'] = set_param('upsample_factor', 4, s='three')
            param_replies['trigger_span_s'] = set_param('trigger_span_s', 3, d=1.0)
        # Two camera frames between sweeps, at their own (sim) times.
        for k in (1, 2):
            target = wall0 + (stamp - sim0) / 1e9 + k * period / 3
            time.sleep(max(0.0, target - time.monotonic()))
            t = sim_now()
            trig_w.write(camera_frame(time_of(t)))
            triggers.append(t)
        target = wall0 + (stamp - sim0) / 1e9 + period
        time.sleep(max(0.0, target - time.monotonic()))
    # Let the last fits and a diagnostics report or two arrive.
    time.sleep(args.tail)
    stop_clock.set()
    result = rec.finish()
    result.update(sweeps=sweeps, triggers=triggers, malformed_sent=malformed_sent, params=param_replies,
                  malformed_kinds=malformed_kinds, absurd_triggers=absurd_sent, sim_end_ns=sim_now())
    print(json.dumps(result), flush=True)


def camera(args):
    p = Participant()
    rec = Recorder(p, meta_only=[args.points_out], diagnostics=True,
                   cloud_qos=RELIABLE_QOS if args.reliable else SENSOR_QOS)
    inputs = p.reader(args.points_in, PointCloud2, SENSOR_QOS)
    trig_w = p.writer(args.trigger, Image, SENSOR_QOS)
    print(json.dumps({'ready': True}), flush=True)
    period_ns = int(1e9 / args.rate)
    pending, sweeps, triggers = [], [], []   # pending: (send at monotonic s, stamp ns)
    start, last_cloud = time.monotonic(), None
    while time.monotonic() - start < args.duration:
        now = time.monotonic()
        for sample in inputs.take(N=20):
            if not sample.sample_info.valid_data:
                continue
            stamp = ns(sample.header.stamp)
            if sweeps and stamp == sweeps[-1]:
                continue
            if sweeps and stamp < sweeps[-1] - 10**9:
                pending = []   # a looped player started over: the old pass's triggers are not asked any more
            elif sweeps and stamp < sweeps[-1]:
                continue       # a late sample (best effort)
            sweeps.append(stamp)
            last_cloud = now
            pending += [(now + k / args.rate, stamp + k * period_ns) for k in range(1, args.per_sweep + 1)]
        due = [x for x in pending if x[0] <= now]
        pending = [x for x in pending if x[0] > now]
        for _, stamp in due:
            trig_w.write(camera_frame(time_of(stamp)))
            triggers.append(stamp)
        if last_cloud is not None and not pending and now - last_cloud > args.idle:
            break
        # Until the next trigger is due (a clouds' poll at least every 5 ms): the peer must not load the machine.
        time.sleep(max(0.0005, min([0.005] + [x[0] - time.monotonic() for x in pending])))
    time.sleep(args.tail)
    result = rec.finish()
    result.update(sweeps=sweeps, triggers=triggers)
    print(json.dumps(result), flush=True)


def param_value(ptype, b=False, i=0, d=0.0, s=''):
    return ParameterValue(type=ptype, bool_value=b, integer_value=i, double_value=d, string_value=s,
                          byte_array_value=[], bool_array_value=[], integer_array_value=[], double_array_value=[],
                          string_array_value=[])


def value_json(v):
    return {'type': v.type, 'bool': v.bool_value, 'integer': v.integer_value, 'double': v.double_value,
            'string': v.string_value}


def params(args):
    """See the module doc. Prints the replies and what came out."""
    cyclone = args.mapping == 'cyclone'
    p = Participant()
    rec = Recorder(p, meta_only=[args.points_out])
    clouds_w = p.writer(args.points_in, PointCloud2, RELIABLE_QOS)
    p_srv = Participant()
    services = {}
    for name, (req_t, rep_t) in service_types(cyclone).items():
        services[name] = (req_t, p_srv.writer(f'{args.node}/{name}Request', req_t, RELIABLE_QOS, prefix='rq'),
                          p_srv.reader(f'{args.node}/{name}Reply', rep_t, RELIABLE_QOS, prefix='rr'))
    deadline = time.monotonic() + 20
    while not (clouds_w.get_publication_matched_status().current_count > 0 and rec.matched(args.points_out) > 0
               and all(w.get_publication_matched_status().current_count > 0
                       and r.get_subscription_matched_status().current_count > 0 for _, w, r in services.values())):
        if time.monotonic() > deadline:
            print(json.dumps({'error': 'node not discovered'}), flush=True)
            return
        time.sleep(0.05)
    time.sleep(0.5)

    guid = int.from_bytes(os.urandom(8), 'little')   # rmw_cyclonedds: the request writer's 64-bit handle
    seq = [0]
    foreign = [0]   # replies that did not echo our request's header
    one_call = threading.Lock()

    def call(name, **members):
        with one_call:
            req_t, writer, reader = services[name]
            seq[0] += 1
            header = {'guid': guid, 'seq': seq[0]} if cyclone else {}
            writer.write(req_t(**header, **members))
            end = time.monotonic() + 5
            while time.monotonic() < end:
                for sample in reader.take(N=10):
                    if not sample.sample_info.valid_data:
                        continue
                    if cyclone and (sample.guid, sample.seq) != (guid, seq[0]):
                        foreign[0] += 1
                        continue
                    return sample
                time.sleep(0.01)
            return None

    replies, switch_ns = {}, [None]

    def record(key, reply, convert):
        replies[key] = None if reply is None else convert(reply)

    def values(r):
        return [value_json(v) for v in r.values]

    def results(r):
        return [{'successful': x.successful, 'reason': x.reason} for x in r.results]

    def first_calls():
        record('list', call('list_parameters', prefixes=[], depth=0), lambda r: list(r.result.names))
        record('get', call('get_parameters', names=['upsample_factor', 'model']), values)
        # Every listed parameter described, upsample_factor and model first.
        listed = [n for n in (replies['list'] or []) if n not in ('upsample_factor', 'model')]
        record('describe', call('describe_parameters', names=['upsample_factor', 'model'] + listed),
               lambda r: [{'name': d.name, 'type': d.type, 'description': d.description, 'read_only': d.read_only,
                           'additional_constraints': d.additional_constraints,
                           'integer_range': [[x.from_value, x.to_value, x.step] for x in d.integer_range],
                           'floating_point_range': [[x.from_value, x.to_value, x.step]
                                                    for x in d.floating_point_range]}
                          for d in r.descriptors])

    def set_calls():
        record('set', call('set_parameters', parameters=[
            Parameter(name='upsample_factor', value=param_value(2, i=args.factor))]), results)
        switch_ns[0] = now_ns()   # the new factor applies to the windows completed from here on
        record('set_bad', call('set_parameters', parameters=[
            Parameter(name='upsample_factor', value=param_value(2, i=0))]), results)
        record('get_after', call('get_parameters', names=['upsample_factor']), values)

    # The calls run beside the clouds, which keep their 10 Hz (a late cloud would break the node's window).
    callers = []
    sweeps = []
    for i in range(args.sweeps):
        stamp = now_ns()
        clouds_w.write(xyzi_cloud(stamp, 'lidar', 2000, 0.05 * i))
        sweeps.append(stamp)
        for at, calls in ((2, first_calls), (args.sweeps // 2, set_calls)):
            if i == at:
                callers.append(threading.Thread(target=calls))
                callers[-1].start()
        time.sleep(max(0.0, stamp / 1e9 + 0.1 - time.time()))
    for caller in callers:
        caller.join()
    time.sleep(args.tail)
    result = rec.finish()
    result.update(replies=replies, sweeps=sweeps, switch_ns=switch_ns[0], foreign_replies=foreign[0])
    print(json.dumps(result), flush=True)


def main():
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest='mode', required=True)
    li = sub.add_parser('listen')
    li.add_argument('--clouds', nargs='*', default=[])
    li.add_argument('--meta-only', nargs='*', default=[])
    li.add_argument('--save-dir')
    li.add_argument('--diagnostics', action='store_true')
    li.add_argument('--rosout', action='store_true')
    li.add_argument('--duration', type=float, default=30)
    li.add_argument('--idle', type=float, default=0)
    li.add_argument('--best-effort', action='store_true', help='cloud readers best effort (sensor-data QoS)')
    sc = sub.add_parser('scenario')
    sc.add_argument('--node', required=True)
    sc.add_argument('--points-in', required=True)
    sc.add_argument('--points-out', required=True)
    sc.add_argument('--trigger', required=True)
    sc.add_argument('--sweeps', type=int, default=14)
    sc.add_argument('--sim-start-ns', type=int, default=1000 * 1_000_000_000)
    sc.add_argument('--tail', type=float, default=2.5)
    ca = sub.add_parser('camera')
    ca.add_argument('--points-in', required=True)
    ca.add_argument('--points-out', required=True)
    ca.add_argument('--trigger', required=True)
    ca.add_argument('--rate', type=float, default=30.0)
    ca.add_argument('--per-sweep', type=int, default=2, help='triggers after each cloud')
    ca.add_argument('--duration', type=float, default=60)
    ca.add_argument('--idle', type=float, default=2.0)
    ca.add_argument('--tail', type=float, default=1.0)
    ca.add_argument('--reliable', action='store_true', help='the output reader reliable (default best effort)')
    pa = sub.add_parser('params')
    pa.add_argument('--mapping', choices=['cyclone', 'enhanced'], required=True)
    pa.add_argument('--node', required=True)
    pa.add_argument('--points-in', required=True)
    pa.add_argument('--points-out', required=True)
    pa.add_argument('--sweeps', type=int, default=30)
    pa.add_argument('--factor', type=int, default=4, help='upsample_factor set halfway')
    pa.add_argument('--tail', type=float, default=2.0)
    args = ap.parse_args()
    {'listen': listen, 'scenario': scenario, 'camera': camera, 'params': params}[args.mode](args)
    sys.stdout.flush()
    os._exit(0)  # do not wait for Cyclone's threads


if __name__ == '__main__':
    main()
