//! rosbag2 interoperability: the real bags in `../shared/data` read by us, bags we write read by an independent
//! implementation (`rosbags`, Python), bags `rosbags` writes read by us, in MCAP and sqlite3 storage; and
//! corrupt files reported as errors.
//!
//! Messages are compared through a common JSON description (`describe` here, `DESCRIBE` in Python): decoded
//! fields, floats as their IEEE bit patterns, point data and raw payloads as CRC-32s.

mod common;

use std::path::Path;

use common::{data, run_python};

use lidar_upsampler::bag::{
    cdr, summarize, BagError, BagMessage, BagReader, BagWriter, MessageSchema, Quaternion, Storage, TfMessage,
    Transform, TransformStamped, Vector3,
};
use lidar_upsampler::cloud::{Header, PointCloud2, PointField, Time};
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

const POINT_CLOUD2: &str = "sensor_msgs/msg/PointCloud2";
const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";
const STRING: &str = "std_msgs/msg/String";

/// Shared by both scripts: a JSON description of a decoded message.
const DESCRIBE: &str = r#"
import json, struct, sys, zlib
from pathlib import Path
from rosbags.rosbag2 import Reader, Writer, StoragePlugin, CompressionMode, CompressionFormat
from rosbags.typesys import Stores, get_typestore

ts = get_typestore(Stores.ROS2_HUMBLE)

def bits(x):
    return struct.unpack('<Q', struct.pack('<d', x))[0]

def stamp(h):
    return [h.stamp.sec, h.stamp.nanosec]

def describe(msgtype, msg, raw):
    d = {'raw_len': len(raw), 'raw_crc32': zlib.crc32(raw)}
    if msgtype == 'sensor_msgs/msg/PointCloud2':
        d.update(stamp=stamp(msg.header), frame_id=msg.header.frame_id, height=msg.height, width=msg.width,
                 fields=[[f.name, f.offset, f.datatype, f.count] for f in msg.fields],
                 is_bigendian=bool(msg.is_bigendian), point_step=msg.point_step, row_step=msg.row_step,
                 data_len=len(msg.data), data_crc32=zlib.crc32(msg.data.tobytes()), is_dense=bool(msg.is_dense))
    elif msgtype == 'tf2_msgs/msg/TFMessage':
        d['transforms'] = [
            {'stamp': stamp(t.header), 'frame_id': t.header.frame_id, 'child_frame_id': t.child_frame_id,
             'translation': [bits(v) for v in (t.transform.translation.x, t.transform.translation.y,
                                               t.transform.translation.z)],
             'rotation': [bits(v) for v in (t.transform.rotation.x, t.transform.rotation.y,
                                            t.transform.rotation.z, t.transform.rotation.w)]}
            for t in msg.transforms]
    elif msgtype == 'std_msgs/msg/String':
        d['data'] = msg.data
    return d

def read(path):
    with Reader(Path(path)) as r:
        conns = [{'topic': c.topic, 'msgtype': c.msgtype, 'msgcount': c.msgcount, 'msgdef': c.msgdef.data,
                  'digest': c.digest, 'expected_msgdef': ts.generate_msgdef(c.msgtype, ros_version=2)[0],
                  'expected_digest': ts.hash_rihs01(c.msgtype)} for c in r.connections]
        msgs = [{'topic': c.topic, 'log_time': t, **describe(c.msgtype, ts.deserialize_cdr(raw, c.msgtype), raw)}
                for c, t, raw in r.messages()]
        return {'message_count': r.message_count, 'start_time': r.start_time, 'end_time': r.end_time,
                'connections': conns, 'messages': msgs}
"#;

/// `python -c READ path`: rosbags' view of a bag.
fn read_script() -> String {
    format!("{DESCRIBE}\nprint(json.dumps(read(sys.argv[1])))\n")
}

/// `python -c WRITE path storage version compression`: rosbags writes a bag (clouds first, then TFs, so the
/// file is not in time order), then prints its own view of it.
fn write_script() -> String {
    format!(
        r#"{DESCRIBE}
path, storage, version, compression = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
PointCloud2 = ts.types['sensor_msgs/msg/PointCloud2']
PointField = ts.types['sensor_msgs/msg/PointField']
Header = ts.types['std_msgs/msg/Header']
Time = ts.types['builtin_interfaces/msg/Time']
TFMessage = ts.types['tf2_msgs/msg/TFMessage']
TransformStamped = ts.types['geometry_msgs/msg/TransformStamped']
Transform = ts.types['geometry_msgs/msg/Transform']
Vector3 = ts.types['geometry_msgs/msg/Vector3']
Quaternion = ts.types['geometry_msgs/msg/Quaternion']
import math
import numpy as np

plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
writer = Writer(Path(path), version=version, storage_plugin=plugin)
if compression == 'storage':
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
elif compression == 'message':
    writer.set_compression(CompressionMode.MESSAGE, CompressionFormat.ZSTD)
fields = [PointField(name=n, offset=o, datatype=d, count=1)
          for n, o, d in (('x', 0, 7), ('y', 4, 7), ('z', 8, 7), ('intensity', 12, 2))]
with writer:
    points = writer.add_connection('/points', PointCloud2.__msgtype__, typestore=ts)
    tf = writer.add_connection('/tf', TFMessage.__msgtype__, typestore=ts)
    for i in range(3):
        width = 4 + i
        data = np.array([(7 * k + i) % 256 for k in range(16 * width)], dtype=np.uint8)
        msg = PointCloud2(header=Header(stamp=Time(sec=100 + i, nanosec=250_000_000 * i), frame_id='lidar'),
                          height=1, width=width, fields=fields, is_bigendian=False, point_step=16,
                          row_step=16 * width, data=data, is_dense=True)
        writer.write(points, (100 + i) * 10**9 + 250_000_000 * i, ts.serialize_cdr(msg, msg.__msgtype__))
    for i in range(3):
        a = 0.3 * i
        t = TransformStamped(header=Header(stamp=Time(sec=100 + i, nanosec=5), frame_id='world'),
                             child_frame_id='lidar',
                             transform=Transform(translation=Vector3(x=1.0 * i, y=-0.5 * i, z=0.125),
                                                 rotation=Quaternion(x=0.0, y=0.0, z=math.sin(a), w=math.cos(a))))
        msg = TFMessage(transforms=[t])
        writer.write(tf, (100 + i) * 10**9 + 5, ts.serialize_cdr(msg, msg.__msgtype__))
print(json.dumps(read(path)))
"#
    )
}

/// `std_msgs/msg/String`, a type with no `.msg` in the project: written with an explicit schema.
#[derive(Serialize, Deserialize)]
struct StringMessage {
    data: String,
}

fn f64_bits(values: &[f64]) -> Value {
    values.iter().map(|v| v.to_bits()).collect()
}

fn stamp(time: &Time) -> Value {
    json!([time.sec, time.nanosec])
}

/// Our description of a message: the same JSON as `DESCRIBE`'s.
fn describe(type_name: &str, message: &BagMessage) -> Value {
    let mut d = json!({
        "topic": &*message.topic,
        "log_time": message.log_time_ns,
        "raw_len": message.data.len(),
        "raw_crc32": crc32fast::hash(&message.data),
    });
    let extra = match type_name {
        POINT_CLOUD2 => {
            let c = message.point_cloud2().unwrap();
            json!({
                "stamp": stamp(&c.header.stamp), "frame_id": c.header.frame_id, "height": c.height,
                "width": c.width, "fields": c.fields.iter().map(|f| json!([f.name, f.offset, f.datatype, f.count]))
                    .collect::<Vec<_>>(),
                "is_bigendian": c.is_bigendian, "point_step": c.point_step, "row_step": c.row_step,
                "data_len": c.data.len(), "data_crc32": crc32fast::hash(&c.data), "is_dense": c.is_dense,
            })
        }
        TF_MESSAGE => {
            let tf = message.tf_message().unwrap();
            let transforms: Vec<Value> = tf
                .transforms
                .iter()
                .map(|t| {
                    let (v, q) = (t.transform.translation, t.transform.rotation);
                    json!({
                        "stamp": stamp(&t.header.stamp), "frame_id": t.header.frame_id,
                        "child_frame_id": t.child_frame_id, "translation": f64_bits(&[v.x, v.y, v.z]),
                        "rotation": f64_bits(&[q.x, q.y, q.z, q.w]),
                    })
                })
                .collect();
            json!({ "transforms": transforms })
        }
        STRING => json!({ "data": message.decode::<StringMessage>().unwrap().data }),
        _ => json!({}),
    };
    d.as_object_mut().unwrap().extend(extra.as_object().unwrap().clone());
    d
}

/// Our reading of a whole bag, described.
fn describe_bag(bag: &BagReader) -> Vec<Value> {
    bag.all_messages()
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            describe(&bag.topic(&m.topic).unwrap().type_name, &m)
        })
        .collect()
}

fn log_times(messages: &[Value]) -> Vec<u64> {
    messages.iter().map(|m| m["log_time"].as_u64().unwrap()).collect()
}

// ---------------------------------------------------------------------------------------------------------------
// (a), (b): the real bags.

#[test]
fn reads_pandaset_clouds_and_tf() {
    let bag = BagReader::open(data("pandaset-002")).unwrap();
    assert_eq!(bag.storage(), Storage::Mcap);
    let topics: Vec<(&str, &str, u64)> =
        bag.topics().iter().map(|t| (t.name.as_str(), t.type_name.as_str(), t.message_count)).collect();
    assert_eq!(topics, [("/pandar64/points", POINT_CLOUD2, 40), ("/tf", TF_MESSAGE, 40)]);
    assert_eq!(bag.topic("/tf").unwrap().schema.as_ref().unwrap().encoding, "ros2msg");

    let mut clouds = Vec::new();
    let mut transforms = Vec::new();
    let mut last = 0;
    for message in bag.all_messages().unwrap() {
        let message = message.unwrap();
        assert!(message.log_time_ns >= last, "log times in order");
        last = message.log_time_ns;
        match &*message.topic {
            "/pandar64/points" => clouds.push((message.log_time_ns, message.point_cloud2().unwrap())),
            _ => transforms.push((message.log_time_ns, message.tf_message().unwrap())),
        }
    }
    assert_eq!((clouds.len(), transforms.len()), (40, 40));
    assert!(clouds.windows(2).all(|w| w[0].0 < w[1].0), "one cloud per sweep, strictly increasing");

    let (log_time, first) = &clouds[0];
    assert_eq!(*log_time, 1_557_539_956_500_022_016);
    // The log time is the header stamp as it came through float64 seconds: equal to well under a microsecond.
    assert!((first.header.stamp.as_nanos() - *log_time as i64).abs() < 1_000, "log time = header stamp");
    assert_eq!(first.header.frame_id, "pandar64");
    let names: Vec<&str> = first.fields.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["x", "y", "z", "intensity", "time"]);
    assert!(first.fields.iter().all(|f| f.datatype == 7 && f.count == 1));
    assert_eq!((first.point_step, first.height, first.is_bigendian), (20, 1, false));
    assert!((100_000..112_000).contains(&first.width), "~106k points, got {}", first.width);
    assert_eq!(first.data.len(), (first.width * first.point_step) as usize);

    for ((cloud_time, cloud), (tf_time, tf)) in clouds.iter().zip(&transforms) {
        assert_eq!(cloud_time, tf_time);
        let [t] = &tf.transforms[..] else { panic!("one transform per message") };
        assert_eq!((t.header.frame_id.as_str(), t.child_frame_id.as_str()), ("world", "pandar64"));
        assert_eq!(t.header.stamp, cloud.header.stamp);
        let q = t.transform.rotation;
        assert!(((q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w) - 1.0).abs() < 1e-6, "unit quaternion");
    }
}

#[test]
fn reads_pandaset_exactly_as_rosbags_does() {
    let path = data("pandaset-002");
    let theirs = run_python(&read_script(), &[path.to_str().unwrap()]);
    let ours = describe_bag(&BagReader::open(&path).unwrap());
    assert_eq!(theirs["messages"].as_array().unwrap().len(), 80);
    assert_eq!(Value::from(ours), theirs["messages"]);
    // The schemas the bag carries are the ones we would write.
    for connection in theirs["connections"].as_array().unwrap() {
        let ours = MessageSchema::known(connection["msgtype"].as_str().unwrap()).unwrap();
        assert_eq!(ours.text, connection["msgdef"].as_str().unwrap());
    }
}

#[test]
fn reads_ouster_clouds() {
    let bag = BagReader::open(data("ouster-os0-8")).unwrap();
    let [topic] = bag.topics() else { panic!("one topic") };
    assert_eq!(
        (topic.name.as_str(), topic.type_name.as_str(), topic.message_count),
        ("/os_cloud_node/points", POINT_CLOUD2, 10)
    );
    let clouds: Vec<PointCloud2> = bag.all_messages().unwrap().map(|m| m.unwrap().point_cloud2().unwrap()).collect();
    assert_eq!(clouds.len(), 10);
    assert!(clouds.windows(2).all(|w| w[0].header.stamp < w[1].header.stamp));
    for cloud in &clouds {
        assert_eq!((cloud.header.frame_id.as_str(), cloud.point_step), ("os_lidar", 48));
        assert_eq!(cloud.data.len(), (cloud.row_step * cloud.height) as usize);
        let layout: Vec<(&str, u32, u8)> =
            cloud.fields.iter().map(|f| (f.name.as_str(), f.offset, f.datatype)).collect();
        for expected in [
            ("x", 0, 7),
            ("y", 4, 7),
            ("z", 8, 7),
            ("intensity", 16, 7),
            ("t", 20, 6),
            ("reflectivity", 24, 4),
            ("range", 32, 6),
        ] {
            assert!(layout.contains(&expected), "{expected:?} in {layout:?}");
        }
        assert!((5_000..=16_384).contains(&(cloud.width * cloud.height)), "{} points", cloud.width * cloud.height);
    }
}

#[test]
fn summarizes_pandaset_as_json_and_table() {
    let summary = summarize(&data("pandaset-002")).unwrap();
    let json = serde_json::to_value(&summary).unwrap();
    let topics = json["topics"].as_array().unwrap();
    let cloud = topics[0].as_object().unwrap();
    let mut keys: Vec<&str> = cloud.keys().map(String::as_str).collect();
    keys.sort();
    assert_eq!(keys, ["count", "fields", "max_points", "min_points", "name", "type"]);
    assert_eq!(topics[0]["fields"], json!(["x", "y", "z", "intensity", "time"]));
    assert_eq!((topics[0]["count"].as_u64(), topics[0]["type"].as_str()), (Some(40), Some(POINT_CLOUD2)));
    let (min, max) = (topics[0]["min_points"].as_u64().unwrap(), topics[0]["max_points"].as_u64().unwrap());
    assert!(100_000 <= min && min <= max && max < 112_000, "{min}..{max}");
    assert_eq!(topics[1], json!({"name": "/tf", "type": TF_MESSAGE, "count": 40}));

    let table = summary.to_string();
    assert!(table.contains("/pandar64/points: point_step 20 bytes, little-endian"), "{table}");
    assert!(
        table.lines().any(|l| l.split_whitespace().collect::<Vec<_>>() == ["time", "16", "FLOAT32", "1"]),
        "{table}"
    );
    assert!(table.lines().any(|l| l.starts_with("/tf ") && l.contains(TF_MESSAGE) && l.contains(" 40")), "{table}");
}

// ---------------------------------------------------------------------------------------------------------------
// (c): bags we write, read by rosbags.

fn cloud(i: u32) -> PointCloud2 {
    let width = 3 + i;
    let field = |name: &str, offset, datatype| PointField { name: name.into(), offset, datatype, count: 1 };
    PointCloud2 {
        header: Header { stamp: Time::new(1_700_000_000 + i as i32, 123_456_789 * i), frame_id: format!("sensor_{i}") },
        height: 1,
        width,
        fields: vec![field("x", 0, 7), field("y", 4, 7), field("z", 8, 7), field("ring", 12, 4)],
        is_bigendian: false,
        point_step: 14,
        row_step: 14 * width,
        data: (0..14 * width).map(|k| (k * 31 + i * 7) as u8).collect(),
        is_dense: i.is_multiple_of(2),
    }
}

fn tf(i: u32) -> TfMessage {
    let angle = 0.4 * i as f64;
    TfMessage {
        transforms: vec![TransformStamped {
            header: Header { stamp: Time::new(1_700_000_000 + i as i32, 5), frame_id: "map".into() },
            child_frame_id: "base_link".into(),
            transform: Transform {
                translation: Vector3 { x: 0.1 * i as f64, y: -3.75, z: 1e-3 },
                rotation: Quaternion { x: 0.0, y: 0.0, z: (angle / 2.0).sin(), w: (angle / 2.0).cos() },
            },
        }],
    }
}

/// The messages `write_our_bag` writes, in log-time order.
fn our_messages() -> Vec<BagMessage> {
    let mut messages = Vec::new();
    for i in 0..3 {
        let c = cloud(i);
        let message = |topic: &str, t: u64, data| BagMessage { topic: topic.into(), log_time_ns: t, data };
        messages.push(message("/cloud", c.header.stamp.as_nanos() as u64, cdr::serialize(&c)));
        messages.push(message("/tf", (1_700_000_000 + i as u64) * 1_000_000_000 + 5, cdr::serialize(&tf(i))));
        messages.push(message("/note", 1_700_000_000_000_000_000 + i as u64 * 700_000_000, {
            cdr::serialize(&StringMessage { data: format!("note {i} ✓") })
        }));
    }
    messages.sort_by_key(|m| m.log_time_ns);
    messages
}

fn type_of(topic: &str) -> &'static str {
    match topic {
        "/cloud" => POINT_CLOUD2,
        "/tf" => TF_MESSAGE,
        _ => STRING,
    }
}

fn write_our_bag(dir: &Path, storage: Storage) {
    let mut bag = BagWriter::create(dir, storage).unwrap();
    bag.add_topic("/cloud", POINT_CLOUD2).unwrap();
    bag.add_topic("/tf", TF_MESSAGE).unwrap();
    let string_schema = MessageSchema { encoding: "ros2msg".into(), text: "string data\n".into() };
    bag.add_topic_with_schema("/note", STRING, string_schema).unwrap();
    // Written out of time order (all of a topic, then the next) to exercise sorting on reading.
    let mut messages = our_messages();
    messages.sort_by_key(|m| (type_of(&m.topic), m.log_time_ns));
    for m in &messages {
        bag.write(&m.topic, m.log_time_ns, &m.data).unwrap();
    }
    bag.finish().unwrap();
}

fn check_rosbags_reads_ours(storage: Storage) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("ours");
    write_our_bag(&dir, storage);
    let file = dir.join(format!("ours_0.{}", storage.extension()));
    assert!(file.is_file(), "storage file named as rosbag2 does");

    let expected: Vec<Value> = our_messages().iter().map(|m| describe(type_of(&m.topic), m)).collect();
    for path in [&dir, &file] {
        let theirs = run_python(&read_script(), &[path.to_str().unwrap()]);
        assert_eq!(theirs["messages"], Value::from(expected.clone()), "{}", path.display());
        assert_eq!(theirs["message_count"], 9);
        let times = log_times(&expected);
        assert_eq!(theirs["start_time"].as_u64(), Some(times[0]));
        assert_eq!(theirs["end_time"].as_u64(), Some(times[8] + 1), "rosbags' end is one past the last");
        let connections = theirs["connections"].as_array().unwrap();
        let summary: Vec<(&str, &str, u64)> = connections
            .iter()
            .map(|c| (c["topic"].as_str().unwrap(), c["msgtype"].as_str().unwrap(), c["msgcount"].as_u64().unwrap()))
            .collect();
        assert_eq!(summary, [("/cloud", POINT_CLOUD2, 3), ("/tf", TF_MESSAGE, 3), ("/note", STRING, 3)]);
        for c in connections {
            assert_eq!(c["msgdef"], c["expected_msgdef"], "schema of {}", c["topic"]);
            // rosbags takes the type hash from metadata.yaml or the sqlite3 topics table, not from MCAP channels.
            let hash_known = path == &dir || storage == Storage::Sqlite3;
            if c["topic"] != "/note" && hash_known {
                assert_eq!(c["digest"], c["expected_digest"], "type hash of {}", c["topic"]);
            }
        }
    }
    // And we read back what we wrote.
    let bag = BagReader::open(&dir).unwrap();
    assert_eq!(bag.all_messages().unwrap().map(Result::unwrap).collect::<Vec<_>>(), our_messages());
    assert_eq!(bag.topic("/note").unwrap().schema.as_ref().unwrap().text, "string data\n");
}

#[test]
fn rosbags_reads_our_mcap_bag() {
    check_rosbags_reads_ours(Storage::Mcap);
}

#[test]
fn rosbags_reads_our_sqlite3_bag() {
    check_rosbags_reads_ours(Storage::Sqlite3);
}

#[test]
fn our_bags_have_rosbag2_layout() {
    let tmp = tempfile::tempdir().unwrap();
    let (mcap_dir, sqlite_dir) = (tmp.path().join("m"), tmp.path().join("s"));
    write_our_bag(&mcap_dir, Storage::Mcap);
    write_our_bag(&sqlite_dir, Storage::Sqlite3);

    for dir in [&mcap_dir, &sqlite_dir] {
        let yaml: serde_norway::Value =
            serde_norway::from_str(&std::fs::read_to_string(dir.join("metadata.yaml")).unwrap()).unwrap();
        let info = &yaml["rosbag2_bagfile_information"];
        let times = log_times(&our_messages().iter().map(|m| describe(type_of(&m.topic), m)).collect::<Vec<_>>());
        assert!(info["version"].as_u64().unwrap() >= 5);
        assert_eq!(info["message_count"].as_u64(), Some(9));
        assert_eq!(info["starting_time"]["nanoseconds_since_epoch"].as_u64(), Some(times[0]));
        assert_eq!(info["duration"]["nanoseconds"].as_u64(), Some(times[8] - times[0]));
        let topics = info["topics_with_message_count"].as_sequence().unwrap();
        assert_eq!(topics.len(), 3);
        assert_eq!(topics[0]["topic_metadata"]["type"].as_str(), Some(POINT_CLOUD2));
        assert_eq!(topics[0]["topic_metadata"]["serialization_format"].as_str(), Some("cdr"));
        assert_eq!(topics[0]["message_count"].as_u64(), Some(3));
        let name = dir.file_name().unwrap().to_str().unwrap();
        let ext = if dir == &mcap_dir { "mcap" } else { "db3" };
        assert_eq!(info["relative_file_paths"][0].as_str(), Some(format!("{name}_0.{ext}").as_str()));
        assert_eq!(info["storage_identifier"].as_str(), Some(if ext == "mcap" { "mcap" } else { "sqlite3" }));
    }

    // MCAP: ros2 profile, ros2msg schemas, cdr channels, zstd chunks.
    let bytes = std::fs::read(mcap_dir.join("m_0.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(summary.chunk_indexes.iter().all(|c| c.compression == "zstd"));
    assert!(summary
        .channels
        .values()
        .all(|c| c.message_encoding == "cdr" && c.schema.as_ref().unwrap().encoding == "ros2msg"));
    let header = mcap::read::LinearReader::new(&bytes).unwrap().next().unwrap().unwrap();
    assert!(matches!(header, mcap::records::Record::Header(h) if h.profile == "ros2"));

    // sqlite3: rosbag2's tables, schema version 4.
    let db = rusqlite::Connection::open(sqlite_dir.join("s_0.db3")).unwrap();
    let mut tables: Vec<String> = db
        .prepare("SELECT name FROM sqlite_master WHERE type = 'table'")
        .unwrap()
        .query_map([], |r| r.get(0))
        .unwrap()
        .map(Result::unwrap)
        .collect();
    tables.sort();
    assert_eq!(tables, ["message_definitions", "messages", "metadata", "schema", "topics"]);
    let version: i64 = db.query_row("SELECT schema_version FROM schema", [], |r| r.get(0)).unwrap();
    assert_eq!(version, 4);
    let count: i64 = db.query_row("SELECT COUNT(*) FROM messages", [], |r| r.get(0)).unwrap();
    assert_eq!(count, 9);
}

// ---------------------------------------------------------------------------------------------------------------
// (d): bags rosbags writes, read by us.

fn check_we_read_rosbags(storage: &str, version: &str, compression: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("theirs");
    let theirs = run_python(&write_script(), &[dir.to_str().unwrap(), storage, version, compression]);
    let bag = BagReader::open(&dir).unwrap();
    let topics: Vec<(&str, &str, u64)> =
        bag.topics().iter().map(|t| (t.name.as_str(), t.type_name.as_str(), t.message_count)).collect();
    assert_eq!(topics, [("/points", POINT_CLOUD2, 3), ("/tf", TF_MESSAGE, 3)]);
    let ours = describe_bag(&bag);
    let times = log_times(&ours);
    assert!(times.windows(2).all(|w| w[0] < w[1]), "interleaved in log-time order: {times:?}");
    assert_eq!(ours[0]["topic"], "/points");
    assert_eq!(ours[1]["topic"], "/tf");
    assert_eq!(ours[0]["width"], 4);
    assert_eq!(ours[0]["fields"][3], json!(["intensity", 12, 2, 1]));
    assert_eq!(Value::from(ours), theirs["messages"]);
    // The same through the bare storage file.
    let file = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e != "yaml"));
    let bare = BagReader::open(file.unwrap()).unwrap();
    assert_eq!(Value::from(describe_bag(&bare)), theirs["messages"]);
}

#[test]
fn reads_rosbags_mcap_v9_zstd_chunks() {
    check_we_read_rosbags("mcap", "9", "storage");
}

#[test]
fn reads_rosbags_mcap_v8_uncompressed() {
    check_we_read_rosbags("mcap", "8", "none");
}

#[test]
fn reads_rosbags_sqlite3_v9_and_v8() {
    check_we_read_rosbags("sqlite3", "9", "none");
    check_we_read_rosbags("sqlite3", "8", "none");
}

#[test]
fn refuses_rosbag2_message_compression_clearly() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("compressed");
    run_python(&write_script(), &[dir.to_str().unwrap(), "mcap", "9", "message"]);
    let err = BagReader::open(&dir).err().expect("message-compressed bags are refused").to_string();
    assert!(err.contains("metadata.yaml") && err.contains("message compression (zstd)"), "{err}");
}

// ---------------------------------------------------------------------------------------------------------------
// Copying, several files, overwriting.

#[test]
fn copies_pandaset_topics_unchanged() {
    let input = BagReader::open(data("pandaset-002")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    for storage in [Storage::Mcap, Storage::Sqlite3] {
        let dir = tmp.path().join(storage.identifier());
        let mut out = BagWriter::create(&dir, storage).unwrap();
        for topic in input.topics() {
            out.add_topic_like(topic).unwrap();
        }
        // The first three sweeps and their transforms.
        let copied: Vec<BagMessage> = input.all_messages().unwrap().take(6).map(Result::unwrap).collect();
        for m in &copied {
            out.write(&m.topic, m.log_time_ns, &m.data).unwrap();
        }
        out.finish().unwrap();

        let back = BagReader::open(&dir).unwrap();
        assert_eq!(back.all_messages().unwrap().map(Result::unwrap).collect::<Vec<_>>(), copied);
        for (a, b) in input.topics().iter().zip(back.topics()) {
            assert_eq!(
                (&a.name, &a.type_name, &a.schema, &a.type_description_hash),
                (&b.name, &b.type_name, &b.schema, &b.type_description_hash)
            );
            assert_eq!(b.message_count, 3);
        }
    }
}

#[test]
fn merges_the_files_of_a_bag_in_time_order() {
    let tmp = tempfile::tempdir().unwrap();
    let write = |name: &str, times: &[u64]| {
        let dir = tmp.path().join(name);
        let mut bag = BagWriter::create(&dir, Storage::Mcap).unwrap();
        bag.add_topic("/tf", TF_MESSAGE).unwrap();
        for &t in times {
            bag.write("/tf", t, &cdr::serialize(&tf(t as u32))).unwrap();
        }
        bag.finish().unwrap();
        dir
    };
    let (a, b) = (write("a", &[0, 20, 40]), write("b", &[10, 30]));
    let joined = tmp.path().join("joined");
    std::fs::create_dir(&joined).unwrap();
    std::fs::rename(a.join("a_0.mcap"), joined.join("a_0.mcap")).unwrap();
    std::fs::rename(b.join("b_0.mcap"), joined.join("b_0.mcap")).unwrap();
    let metadata = std::fs::read_to_string(a.join("metadata.yaml")).unwrap();
    let metadata =
        metadata.replace("relative_file_paths:\n  - a_0.mcap", "relative_file_paths:\n  - a_0.mcap\n  - b_0.mcap");
    assert!(metadata.contains("b_0.mcap"), "{metadata}");
    std::fs::write(joined.join("metadata.yaml"), metadata).unwrap();

    let bag = BagReader::open(&joined).unwrap();
    assert_eq!(bag.topics()[0].message_count, 5);
    assert_eq!(BagReader::open(joined.join("metadata.yaml")).unwrap().topics(), bag.topics());
    let times: Vec<u64> = bag.all_messages().unwrap().map(|m| m.unwrap().log_time_ns).collect();
    assert_eq!(times, [0, 10, 20, 30, 40]);
    let tf30 = bag.all_messages().unwrap().map(Result::unwrap).find(|m| m.log_time_ns == 30).unwrap();
    assert_eq!(tf30.tf_message().unwrap(), tf(30));
}

#[test]
fn refuses_to_overwrite_and_unknown_names() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("bag");
    let mut bag = BagWriter::create(&dir, Storage::Sqlite3).unwrap();
    assert!(matches!(BagWriter::create(&dir, Storage::Mcap), Err(BagError::AlreadyExists { .. })));
    assert!(matches!(bag.add_topic("/img", "sensor_msgs/msg/Image"), Err(BagError::UnknownType(_))));
    bag.add_topic("/tf", TF_MESSAGE).unwrap();
    assert!(matches!(bag.add_topic("/tf", TF_MESSAGE), Err(BagError::DuplicateTopic(_))));
    assert!(matches!(bag.write("/nope", 1, &[]), Err(BagError::UnknownTopic(_))));
    bag.finish().unwrap();
    let read = BagReader::open(&dir).unwrap();
    assert!(matches!(read.messages(&["/nope"]), Err(BagError::NoSuchTopic { .. })));
    assert_eq!(read.all_messages().unwrap().count(), 0);
}

// ---------------------------------------------------------------------------------------------------------------
// (e): corrupt files.

#[test]
fn corrupt_and_truncated_files_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("good");
    write_our_bag(&dir, Storage::Mcap);
    let bytes = std::fs::read(dir.join("good_0.mcap")).unwrap();

    let bad = tmp.path().join("bad.mcap");
    for len in [0, 7, 100, bytes.len() / 3, bytes.len() / 2, bytes.len() - 9, bytes.len() - 1] {
        std::fs::write(&bad, &bytes[..len]).unwrap();
        let err = BagReader::open(&bad).err().unwrap_or_else(|| panic!("truncated to {len} bytes opened")).to_string();
        assert!(err.contains("bad.mcap") && err.contains("corrupt MCAP"), "{len}: {err}");
    }

    // Zeroed chunk contents: the summary is intact, so the file opens; reading it fails.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let chunk = &summary.chunk_indexes[0];
    let start = chunk.compressed_data_offset().unwrap() as usize;
    let mut zeroed = bytes.clone();
    zeroed[start..start + chunk.compressed_size as usize].fill(0);
    std::fs::write(&bad, &zeroed).unwrap();
    let bag = BagReader::open(&bad).unwrap();
    let err = bag.all_messages().unwrap().find_map(Result::err).expect("a corrupt chunk is an error").to_string();
    assert!(err.contains("bad.mcap") && err.contains(&format!("offset {start}")), "{err}");

    // A string length far past its record (found by `fuzz/run mcap_bag`): `mcap` would reserve the
    // declared 4 GiB before reading; the reader refuses the record first and says which field of which record.
    let topic = b"\x06\x00\x00\x00/cloud";
    let at = bytes.windows(topic.len()).rposition(|w| w == topic).expect("the summary's /cloud channel record");
    let mut huge = bytes.clone();
    huge[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    std::fs::write(&bad, &huge).unwrap();
    let err = BagReader::open(&bad).err().expect("a corrupt channel record is an error").to_string();
    assert!(err.contains("channel record: topic of 4294967295 bytes runs past the record's end"), "{err}");

    // A payload that is not the type it claims.
    let message = BagMessage { topic: "/cloud".into(), log_time_ns: 7, data: cdr::serialize(&tf(1)) };
    let err = message.point_cloud2().unwrap_err().to_string();
    assert!(err.starts_with("topic /cloud, message at 7 ns: CDR"), "{err}");

    // Not a database, not a bag.
    let db = tmp.path().join("bad.db3");
    std::fs::write(&db, b"definitely not sqlite, just some bytes that go on for a while......").unwrap();
    let err = BagReader::open(&db).err().unwrap().to_string();
    assert!(err.contains("bad.db3"), "{err}");
    assert!(matches!(BagReader::open(tmp.path()), Err(BagError::NotABag { .. })));
    assert!(matches!(BagReader::open(tmp.path().join("missing.mcap")), Err(BagError::Io { .. })));
}
