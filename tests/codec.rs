//! PointCloud2 codec: hand-built messages with known bytes, malformed messages, and property tests over random
//! layouts (round trip byte for byte; non-finite points dropped; no input makes decoding panic).

use lidar_upsampler::cloud::{
    decode, encode, Attribute, Cloud, CodecError, Column, Datatype, Header, PointCloud2, PointField, Time,
    TimeReference, TimeUnit,
};
use proptest::prelude::*;

fn field(name: &str, offset: u32, datatype: Datatype, count: u32) -> PointField {
    PointField { name: name.into(), offset, datatype: datatype.code(), count }
}

fn xyz_fields() -> Vec<PointField> {
    vec![field("x", 0, Datatype::F32, 1), field("y", 4, Datatype::F32, 1), field("z", 8, Datatype::F32, 1)]
}

fn message(fields: Vec<PointField>, point_step: u32, width: u32, height: u32, data: Vec<u8>) -> PointCloud2 {
    PointCloud2 {
        header: Header { stamp: Time::new(10, 500), frame_id: "lidar".into() },
        height,
        width,
        fields,
        is_bigendian: false,
        point_step,
        row_step: point_step * width,
        data,
        is_dense: true,
    }
}

#[test]
fn decodes_a_hand_built_big_endian_cloud() {
    // Two points: x y z float32 then intensity uint16 at 12, 2 bytes of padding: point_step 16, big-endian.
    let mut data = Vec::new();
    for (p, intensity) in [([1.0f32, -2.0, 0.5], 300u16), ([3.0, 4.0, -8.25], 7)] {
        for c in p {
            data.extend_from_slice(&c.to_be_bytes());
        }
        data.extend_from_slice(&intensity.to_be_bytes());
        data.extend_from_slice(&[0, 0]);
    }
    assert_eq!(&data[..4], &[0x3f, 0x80, 0, 0]);
    let mut fields = xyz_fields();
    fields.push(field("intensity", 12, Datatype::U16, 1));
    let mut msg = message(fields, 16, 2, 1, data);
    msg.is_bigendian = true;
    let (cloud, report) = decode(&msg).unwrap();
    assert_eq!(report.dropped_invalid, 0);
    assert_eq!(cloud.xyz, vec![[1.0, -2.0, 0.5], [3.0, 4.0, -8.25]]);
    assert_eq!(cloud.attribute("intensity").unwrap().values, Column::U16(vec![300, 7]));
    assert_eq!(cloud.frame_id, "lidar");
    assert_eq!(cloud.stamp, Time::new(10, 500));
    assert_eq!(encode(&cloud), msg);
}

#[test]
fn decodes_the_ouster_layout_and_its_time_field() {
    // The Ouster driver's 48-byte point: x y z @0/4/8, intensity f32 @16, t u32 ns @20, reflectivity u16 @24,
    // ring u16 @26, ambient u16 @28, range u32 @32; everything else padding.
    let fields = vec![
        field("x", 0, Datatype::F32, 1),
        field("y", 4, Datatype::F32, 1),
        field("z", 8, Datatype::F32, 1),
        field("intensity", 16, Datatype::F32, 1),
        field("t", 20, Datatype::U32, 1),
        field("reflectivity", 24, Datatype::U16, 1),
        field("ring", 26, Datatype::U16, 1),
        field("ambient", 28, Datatype::U16, 1),
        field("range", 32, Datatype::U32, 1),
    ];
    let mut data = vec![0u8; 48 * 3];
    for i in 0..3usize {
        let r = &mut data[48 * i..48 * (i + 1)];
        r[0..4].copy_from_slice(&(i as f32).to_le_bytes());
        r[4..8].copy_from_slice(&1.5f32.to_le_bytes());
        r[8..12].copy_from_slice(&(-0.25f32).to_le_bytes());
        r[16..20].copy_from_slice(&(10.0f32 * i as f32).to_le_bytes());
        r[20..24].copy_from_slice(&(25_000_000u32 * i as u32).to_le_bytes());
        r[24..26].copy_from_slice(&(100u16 + i as u16).to_le_bytes());
        r[26..28].copy_from_slice(&(i as u16).to_le_bytes());
        r[32..36].copy_from_slice(&(1500u32 + i as u32).to_le_bytes());
    }
    let msg = message(fields, 48, 3, 1, data);
    let (mut cloud, _) = decode(&msg).unwrap();
    let time = cloud.point_time.clone().unwrap();
    assert_eq!((time.field.as_str(), time.unit, time.reference), ("t", TimeUnit::Nanoseconds, TimeReference::Stamp));
    assert_eq!(cloud.relative_times().unwrap(), vec![0.0, 0.025, 0.05]);
    assert_eq!(cloud.attribute("range").unwrap().values, Column::U32(vec![1500, 1501, 1502]));
    assert_eq!(encode(&cloud), msg);
    cloud.set_relative_times(&[0.001, 0.002, 0.003]);
    assert_eq!(cloud.attribute("t").unwrap().values, Column::U32(vec![1_000_000, 2_000_000, 3_000_000]));
}

#[test]
fn infers_epoch_seconds_for_a_float64_timestamp_field() {
    let mut fields = xyz_fields();
    fields.push(field("timestamp", 16, Datatype::F64, 1));
    let mut data = vec![0u8; 24 * 2];
    data[16..24].copy_from_slice(&1_700_000_000.05f64.to_le_bytes());
    data[40..48].copy_from_slice(&1_700_000_000.1f64.to_le_bytes());
    let mut msg = message(fields, 24, 2, 1, data);
    msg.header.stamp = Time::new(1_700_000_000, 100_000_000);
    let (cloud, _) = decode(&msg).unwrap();
    let time = cloud.point_time.clone().unwrap();
    assert_eq!((time.unit, time.reference), (TimeUnit::Seconds, TimeReference::Epoch));
    let rel = cloud.relative_times().unwrap();
    assert!((rel[0] + 0.05).abs() < 1e-6 && rel[1].abs() < 1e-6, "{rel:?}");
}

#[test]
fn drops_and_counts_non_finite_points_of_an_organised_cloud() {
    // 2×2 organised cloud with 4 bytes of row padding; one NaN point and one +Inf point.
    let coords = [[1.0f32, 2.0, 3.0], [f32::NAN, 0.0, 0.0], [4.0, 5.0, 6.0], [0.0, f32::INFINITY, 0.0]];
    let mut data = vec![0u8; 28 * 2];
    for (i, p) in coords.iter().enumerate() {
        let base = (i / 2) * 28 + (i % 2) * 12;
        for (a, c) in p.iter().enumerate() {
            data[base + 4 * a..base + 4 * a + 4].copy_from_slice(&c.to_le_bytes());
        }
    }
    let mut msg = message(xyz_fields(), 12, 2, 2, data);
    msg.row_step = 28;
    msg.is_dense = false;
    let (cloud, report) = decode(&msg).unwrap();
    assert_eq!(report.dropped_invalid, 2);
    assert_eq!(cloud.xyz, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    let out = encode(&cloud);
    assert_eq!((out.height, out.width, out.row_step, out.data.len()), (1, 2, 24, 24));
    assert!(out.is_dense);
}

#[test]
fn a_dense_organised_cloud_keeps_its_grid_and_row_padding() {
    let mut data = vec![0u8; 16 * 3];
    for row in 0..3 {
        data[row * 16..row * 16 + 4].copy_from_slice(&(row as f32).to_le_bytes());
    }
    let mut msg = message(xyz_fields(), 12, 1, 3, data);
    msg.row_step = 16;
    let (cloud, _) = decode(&msg).unwrap();
    assert_eq!(cloud.len(), 3);
    assert_eq!(encode(&cloud), msg);
}

#[test]
fn malformed_messages_are_typed_errors() {
    let ok = message(xyz_fields(), 12, 2, 1, vec![0; 24]);
    assert!(decode(&ok).is_ok());

    let mut m = ok.clone();
    m.data.pop();
    assert!(matches!(decode(&m), Err(CodecError::DataLength { actual: 23, expected: 24, .. })));
    let mut m = ok.clone();
    m.data.push(0);
    assert!(matches!(decode(&m), Err(CodecError::DataLength { actual: 25, .. })));
    let mut m = ok.clone();
    m.row_step = 20;
    assert!(matches!(decode(&m), Err(CodecError::RowStepTooSmall { row_step: 20, .. })));
    let mut m = ok.clone();
    m.fields[2].offset = 10;
    assert!(matches!(decode(&m), Err(CodecError::FieldPastPointStep { end: 14, point_step: 12, .. })));
    let mut m = ok.clone();
    m.fields.remove(1);
    assert_eq!(decode(&m).unwrap_err(), CodecError::MissingCoordinate("y"));
    let mut m = ok.clone();
    m.fields[0].datatype = 9;
    assert_eq!(decode(&m).unwrap_err(), CodecError::UnknownDatatype { field: "x".into(), code: 9 });
    let mut m = ok.clone();
    m.fields[0].datatype = 0;
    assert!(matches!(decode(&m), Err(CodecError::UnknownDatatype { code: 0, .. })));
    let mut m = ok.clone();
    m.width = 1 << 16;
    m.height = 1 << 16;
    m.row_step = 12 << 16;
    assert!(matches!(decode(&m), Err(CodecError::SizeOverflow { .. })));
    let mut m = ok.clone();
    m.point_step = 0;
    m.row_step = 0;
    m.fields = vec![field("x", 0, Datatype::I8, 0)];
    assert!(matches!(decode(&m), Err(CodecError::ZeroCount { .. })));
    let mut m = ok.clone();
    m.fields = vec![];
    m.point_step = 0;
    m.row_step = 0;
    m.data = vec![];
    assert_eq!(decode(&m).unwrap_err(), CodecError::MissingCoordinate("x"));
    let mut m = ok.clone();
    m.fields.push(field("x", 0, Datatype::F32, 1));
    assert!(matches!(decode(&m), Err(CodecError::DuplicateField { .. })));
    let mut m = ok.clone();
    m.fields[1].count = 2;
    m.fields[2].offset = 0;
    assert!(matches!(decode(&m), Err(CodecError::CoordinateCount { count: 2, .. })));
    // Error messages say what is wrong in words.
    let text = decode(&message(xyz_fields(), 12, 2, 1, vec![0; 23])).unwrap_err().to_string();
    assert!(text.contains("23 bytes") && text.contains("24"), "{text}");
}

/// Found by `fuzz/run point_cloud2`: a layout whose y (uint32 at offset 5) and z (float32 at offset 8)
/// share a byte decoded, but its values could not be encoded back (writing z changed y). Fields that share bytes
/// are refused unless they are an alias (same offset, type and count), which decodes and round-trips.
#[test]
fn fields_sharing_bytes_are_refused_unless_they_are_an_alias() {
    let fields =
        vec![field("x", 0, Datatype::U32, 1), field("y", 5, Datatype::U32, 1), field("z", 8, Datatype::F32, 1)];
    let overlapping = message(fields, 12, 2, 1, (0..24).collect());
    assert_eq!(
        decode(&overlapping).unwrap_err(),
        CodecError::OverlappingFields { first: "y".into(), second: "z".into() }
    );
    assert_eq!(CodecError::OverlappingFields { first: "y".into(), second: "z".into() }.kind(), "overlapping_fields");
    // `intensity` and `reflectivity` naming the same float: an alias.
    let mut fields = xyz_fields();
    fields.extend([field("intensity", 12, Datatype::F32, 1), field("reflectivity", 12, Datatype::F32, 1)]);
    let data: Vec<u8> = [1.0f32, 2.0, 3.0, 40.0, 4.0, 5.0, 6.0, 70.0].iter().flat_map(|v| v.to_le_bytes()).collect();
    let alias = message(fields, 16, 2, 1, data);
    let (cloud, _) = decode(&alias).unwrap();
    assert_eq!(cloud.xyz, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    assert_eq!(encode(&cloud).data, alias.data);
    // A different type at the same offset is not an alias.
    let mut m = alias.clone();
    m.fields[4].datatype = Datatype::U32.code();
    assert!(matches!(decode(&m), Err(CodecError::OverlappingFields { .. })));
}

#[test]
fn zero_point_step_with_points_is_rejected() {
    let m = PointCloud2 {
        fields: vec![field("x", 0, Datatype::U8, 1), field("y", 0, Datatype::U8, 1), field("z", 0, Datatype::U8, 1)],
        point_step: 0,
        width: 1,
        height: 1,
        row_step: 0,
        ..Default::default()
    };
    // A u8 at offset 0 already extends past point_step 0.
    assert!(decode(&m).is_err());
}

#[test]
fn a_cloud_built_in_code_encodes_in_a_packed_layout() {
    let cloud = Cloud::from_columns(
        "base",
        Time::new(1, 2),
        vec![[1.0, 2.0, 3.0]],
        vec![Attribute::new("ring", 1, Column::U16(vec![5]))],
        None,
    );
    let msg = encode(&cloud);
    assert_eq!(msg.point_step, 14);
    assert_eq!(msg.fields[3], field("ring", 12, Datatype::U16, 1));
    assert_eq!(&msg.data[12..14], &[5, 0]);
    let (back, _) = decode(&msg).unwrap();
    assert_eq!(back, cloud);
}

/// A random point layout: fields with random datatypes, counts, order and padding.
#[derive(Debug, Clone)]
struct RandomLayout {
    fields: Vec<PointField>,
    point_step: u32,
    big_endian: bool,
    width: u32,
    height: u32,
    row_padding: u32,
}

fn datatype() -> impl Strategy<Value = Datatype> {
    prop::sample::select(Datatype::ALL.to_vec())
}

fn random_layout() -> impl Strategy<Value = RandomLayout> {
    let extra = prop::collection::vec((datatype(), 1u32..4, 0u32..4), 0..5);
    let coords =
        prop::collection::vec((prop::sample::select(vec![Datatype::F32, Datatype::F64, Datatype::I16]), 0u32..3), 3);
    (coords, extra, any::<bool>(), 0u32..12, 1u32..4, 0u32..8, 0u32..6, any::<u64>()).prop_map(
        |(coords, extra, big_endian, width, height, row_padding, tail, order_seed)| {
            let mut specs: Vec<(String, Datatype, u32, u32)> =
                ["x", "y", "z"].iter().zip(coords).map(|(n, (dt, pad))| (n.to_string(), dt, 1, pad)).collect();
            specs.extend(extra.into_iter().enumerate().map(|(i, (dt, count, pad))| (format!("f{i}"), dt, count, pad)));
            // Deterministic shuffle of field order from the seed.
            let mut s = order_seed;
            for i in (1..specs.len()).rev() {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                specs.swap(i, (s >> 33) as usize % (i + 1));
            }
            let mut offset = 0;
            let fields = specs
                .into_iter()
                .map(|(name, dt, count, pad)| {
                    offset += pad;
                    let f = field(&name, offset, dt, count);
                    offset += dt.size() as u32 * count;
                    f
                })
                .collect();
            RandomLayout { fields, point_step: offset + tail, big_endian, width, height, row_padding }
        },
    )
}

/// Fills a message for `layout`: coordinates from `coords` (values exact in f32 and in their datatype), other
/// fields from `noise` bytes; padding stays zero.
fn fill(layout: &RandomLayout, coords: &[f32], noise: &[u8]) -> PointCloud2 {
    let n = (layout.width * layout.height) as usize;
    let row_step = layout.width * layout.point_step + layout.row_padding;
    let mut data = vec![0u8; (row_step * layout.height) as usize];
    let mut k = 0;
    for i in 0..n {
        let base =
            (i / layout.width as usize) * row_step as usize + (i % layout.width as usize) * layout.point_step as usize;
        for (fi, f) in layout.fields.iter().enumerate() {
            let dt = Datatype::from_code(f.datatype).unwrap();
            let at = base + f.offset as usize;
            let axis = ["x", "y", "z"].iter().position(|a| *a == f.name);
            if let Some(a) = axis {
                let v = coords[(3 * i + a) % coords.len()];
                let bytes: Vec<u8> = match (dt, layout.big_endian) {
                    (Datatype::F32, false) => v.to_le_bytes().to_vec(),
                    (Datatype::F32, true) => v.to_be_bytes().to_vec(),
                    (Datatype::F64, false) => (v as f64).to_le_bytes().to_vec(),
                    (Datatype::F64, true) => (v as f64).to_be_bytes().to_vec(),
                    (_, false) => (v as i16).to_le_bytes().to_vec(),
                    (_, true) => (v as i16).to_be_bytes().to_vec(),
                };
                data[at..at + bytes.len()].copy_from_slice(&bytes);
            } else {
                for b in 0..dt.size() * f.count as usize {
                    data[at + b] = noise[(k + fi * 7 + b) % noise.len()];
                }
                k += 3;
            }
        }
    }
    PointCloud2 {
        header: Header { stamp: Time::new(3, 4), frame_id: "f".into() },
        height: layout.height,
        width: layout.width,
        fields: layout.fields.clone(),
        is_bigendian: layout.big_endian,
        point_step: layout.point_step,
        row_step,
        data,
        is_dense: true,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn dense_clouds_round_trip_byte_for_byte(
        layout in random_layout(),
        coords in prop::collection::vec(-1000i16..1000, 3..40),
        noise in prop::collection::vec(any::<u8>(), 1..64),
    ) {
        let coords: Vec<f32> = coords.into_iter().map(|c| c as f32 * 0.5).collect();
        let msg = fill(&layout, &coords, &noise);
        let (cloud, report) = decode(&msg).unwrap();
        prop_assert_eq!(report.dropped_invalid, 0);
        prop_assert_eq!(cloud.len(), (layout.width * layout.height) as usize);
        let out = encode(&cloud);
        if layout.height == 1 || cloud.is_empty() {
            prop_assert_eq!(out.data.len(), msg.data.len());
        }
        if !cloud.is_empty() {
            prop_assert_eq!(&out, &msg);
        }
    }

    #[test]
    fn non_finite_points_are_dropped_and_the_rest_kept_in_order(
        layout in random_layout(),
        bad in prop::collection::vec(any::<bool>(), 1..16),
    ) {
        prop_assume!(layout.fields.iter().any(|f| f.name == "x" && f.datatype != Datatype::I16.code()));
        let n = (layout.width * layout.height) as usize;
        let coords: Vec<f32> = (0..3 * n.max(1)).map(|i| i as f32).collect();
        let mut msg = fill(&layout, &coords, &[1, 2, 3]);
        msg.is_dense = false;
        let x = layout.fields.iter().find(|f| f.name == "x").unwrap().clone();
        let mut expected = Vec::new();
        for i in 0..n {
            let base = (i / layout.width as usize) * msg.row_step as usize
                + (i % layout.width as usize) * layout.point_step as usize + x.offset as usize;
            if bad[i % bad.len()] {
                let bytes = match (Datatype::from_code(x.datatype).unwrap(), layout.big_endian) {
                    (Datatype::F32, false) => f32::NAN.to_le_bytes().to_vec(),
                    (Datatype::F32, true) => f32::NAN.to_be_bytes().to_vec(),
                    (_, false) => f64::NEG_INFINITY.to_le_bytes().to_vec(),
                    (_, true) => f64::NEG_INFINITY.to_be_bytes().to_vec(),
                };
                msg.data[base..base + bytes.len()].copy_from_slice(&bytes);
            } else {
                expected.push(i);
            }
        }
        let (cloud, report) = decode(&msg).unwrap();
        prop_assert_eq!(report.dropped_invalid, n - expected.len());
        let want: Vec<f32> = expected.iter().map(|&i| coords[(3 * i + 1) % coords.len()]).collect();
        let got: Vec<f32> = cloud.xyz.iter().map(|p| p[1]).collect();
        prop_assert_eq!(got, want);
        let out = encode(&cloud);
        prop_assert_eq!((out.width * out.height) as usize, expected.len());
        if report.dropped_invalid > 0 {
            prop_assert_eq!(out.data.len(), expected.len() * layout.point_step as usize);
        }
    }

    #[test]
    fn arbitrary_headers_never_panic(
        fields in prop::collection::vec(("[xyzab]", 0u32..40, 0u8..10, 0u32..4), 0..6),
        point_step in 0u32..48,
        width in 0u32..16,
        height in 0u32..4,
        row_step in 0u32..400,
        len in 0usize..800,
        big in any::<bool>(),
    ) {
        let msg = PointCloud2 {
            fields: fields.into_iter().map(|(name, offset, datatype, count)| PointField { name, offset, datatype, count }).collect(),
            point_step, width, height, row_step, data: vec![0x7f; len], is_bigendian: big, ..Default::default()
        };
        if let Ok((cloud, _)) = decode(&msg) {
            let out = encode(&cloud);
            prop_assert_eq!(out.data.len(), out.row_step as usize * out.height as usize);
        }
    }
}
