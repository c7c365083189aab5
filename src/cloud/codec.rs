//! The PointCloud2 ⇄ `Cloud` codec.
//!
//! Decoding accepts every layout a driver can send: the eight PointField datatypes, `count > 1`, either
//! endianness, padding inside a point record, organised clouds (`height > 1`) with row padding (`row_step`), and
//! non-dense clouds, whose points with a non-finite x, y or z are dropped and counted. Everything else about the
//! message is checked first, so a malformed message is a `CodecError` with a readable message, never a panic.
//!
//! Encoding writes exactly the layout the cloud was decoded from (fields, offsets, datatypes, endianness,
//! `point_step`; the grid and `row_step` while every grid point is still present), with padding bytes zeroed,
//! so a dense cloud round-trips byte for byte. Coordinates are held as `f32`: float64 or integer coordinates
//! round-trip exactly when their values are representable in `f32`, which is what sensors produce.
//!
//! The per-point time field is found by name (`time`, `t`, `timestamp`, `time_stamp`); its unit and reference
//! are inferred from the datatype and the magnitude of the values (see `infer_point_time`).

use super::with_column;
use super::{
    Attribute, Cloud, Column, Datatype, FieldSlot, Header, Organization, PointCloud2, PointField, PointLayout,
    PointTime, TimeReference, TimeUnit, TIME_FIELD_NAMES,
};

/// Why a PointCloud2 could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CodecError {
    #[error("field '{field}' has unknown datatype {code} (PointField datatypes are 1..=8)")]
    UnknownDatatype { field: String, code: u8 },
    #[error("field '{field}' has count 0")]
    ZeroCount { field: String },
    #[error("field '{field}' appears twice")]
    DuplicateField { field: String },
    #[error("fields '{first}' and '{second}' share bytes without being the same bytes (an alias)")]
    OverlappingFields { first: String, second: String },
    #[error("field '{field}' spans bytes {offset}..{end}, past point_step {point_step}")]
    FieldPastPointStep { field: String, offset: u64, end: u64, point_step: u32 },
    #[error("no '{0}' field: a point cloud needs x, y and z")]
    MissingCoordinate(&'static str),
    #[error("coordinate field '{field}' has count {count}; x, y and z must have count 1")]
    CoordinateCount { field: String, count: u32 },
    #[error("width {width} × height {height} × point_step {point_step} overflows")]
    SizeOverflow { width: u32, height: u32, point_step: u32 },
    #[error("point_step is 0 but the cloud has {points} points")]
    ZeroPointStep { points: u64 },
    #[error("row_step {row_step} is smaller than width {width} × point_step {point_step}")]
    RowStepTooSmall { row_step: u32, width: u32, point_step: u32 },
    #[error("data is {actual} bytes but row_step {row_step} × height {height} = {expected}")]
    DataLength { actual: usize, expected: u64, row_step: u32, height: u32 },
}

impl CodecError {
    /// A short stable name of the kind of problem, for counters (`/diagnostics` keys `malformed_<kind>`).
    pub fn kind(&self) -> &'static str {
        match self {
            CodecError::UnknownDatatype { .. } => "unknown_datatype",
            CodecError::ZeroCount { .. } => "zero_count",
            CodecError::DuplicateField { .. } => "duplicate_field",
            CodecError::OverlappingFields { .. } => "overlapping_fields",
            CodecError::FieldPastPointStep { .. } => "field_past_point_step",
            CodecError::MissingCoordinate(_) => "missing_coordinate",
            CodecError::CoordinateCount { .. } => "coordinate_count",
            CodecError::SizeOverflow { .. } => "size_overflow",
            CodecError::ZeroPointStep { .. } => "zero_point_step",
            CodecError::RowStepTooSmall { .. } => "row_step_too_small",
            CodecError::DataLength { .. } => "data_length",
        }
    }
}

/// What decoding noticed besides the cloud itself.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DecodeReport {
    /// Points dropped because x, y or z was NaN or infinite.
    pub dropped_invalid: usize,
}

/// A fixed-size PointField element that can be read from and written to bytes of either endianness.
trait Scalar: Copy {
    const SIZE: usize;
    fn read(bytes: &[u8], big_endian: bool) -> Self;
    fn write(self, bytes: &mut [u8], big_endian: bool);
}

macro_rules! impl_scalar {
    ($($t:ty),*) => {$(
        impl Scalar for $t {
            const SIZE: usize = std::mem::size_of::<$t>();
            #[inline(always)]
            fn read(bytes: &[u8], big_endian: bool) -> Self {
                let raw = bytes[..Self::SIZE].try_into().unwrap();
                if big_endian { <$t>::from_be_bytes(raw) } else { <$t>::from_le_bytes(raw) }
            }
            #[inline(always)]
            fn write(self, bytes: &mut [u8], big_endian: bool) {
                let raw = if big_endian { self.to_be_bytes() } else { self.to_le_bytes() };
                bytes[..Self::SIZE].copy_from_slice(&raw);
            }
        }
    )*};
}
impl_scalar!(i8, u8, i16, u16, i32, u32, f32, f64);

/// Geometry of the message's data block, validated.
struct Grid {
    width: usize,
    height: usize,
    point_step: usize,
    row_step: usize,
}

impl Grid {
    fn points(&self) -> usize {
        self.width * self.height
    }

    /// The used bytes of each row (row padding cut off); records are `point_step` chunks of them.
    fn rows<'a>(&self, data: &'a [u8]) -> impl Iterator<Item = &'a [u8]> + 'a {
        let (row_step, used) = (self.row_step.max(1), self.width * self.point_step);
        let data = if self.points() == 0 { &data[..0] } else { data };
        data.chunks_exact(row_step).map(move |row| &row[..used])
    }

    fn rows_mut<'a>(&self, data: &'a mut [u8]) -> impl Iterator<Item = &'a mut [u8]> + 'a {
        let (row_step, used) = (self.row_step.max(1), self.width * self.point_step);
        let data = if self.points() == 0 { &mut data[..0] } else { data };
        data.chunks_exact_mut(row_step).map(move |row| &mut row[..used])
    }
}

/// Checks everything about the layout before a byte is read.
fn validate(msg: &PointCloud2) -> Result<(PointLayout, Grid), CodecError> {
    let mut fields: Vec<FieldSlot> = Vec::with_capacity(msg.fields.len());
    for f in &msg.fields {
        let datatype = Datatype::from_code(f.datatype)
            .ok_or_else(|| CodecError::UnknownDatatype { field: f.name.clone(), code: f.datatype })?;
        if f.count == 0 {
            return Err(CodecError::ZeroCount { field: f.name.clone() });
        }
        if fields.iter().any(|g| g.name == f.name) {
            return Err(CodecError::DuplicateField { field: f.name.clone() });
        }
        let end = f.offset as u64 + datatype.size() as u64 * f.count as u64;
        if end > msg.point_step as u64 {
            return Err(CodecError::FieldPastPointStep {
                field: f.name.clone(),
                offset: f.offset as u64,
                end,
                point_step: msg.point_step,
            });
        }
        // Two names for the same bytes (same offset, type and count) are an alias; any other shared byte would
        // make the fields' values depend on each other, and no encoding could write both back.
        let (start, size) = (f.offset as usize, datatype.size() * f.count as usize);
        if let Some(g) = fields.iter().find(|g| {
            let g_size = g.datatype.size() * g.count;
            let overlaps = start < g.offset + g_size && g.offset < start + size;
            let alias = g.offset == start && g.datatype == datatype && g.count == f.count as usize;
            overlaps && !alias
        }) {
            return Err(CodecError::OverlappingFields { first: g.name.clone(), second: f.name.clone() });
        }
        fields.push(FieldSlot { name: f.name.clone(), offset: f.offset as usize, datatype, count: f.count as usize });
    }
    for axis in ["x", "y", "z"] {
        let slot = fields.iter().find(|f| f.name == axis).ok_or(CodecError::MissingCoordinate(axis))?;
        if slot.count != 1 {
            return Err(CodecError::CoordinateCount { field: axis.to_string(), count: slot.count as u32 });
        }
    }
    let overflow = CodecError::SizeOverflow { width: msg.width, height: msg.height, point_step: msg.point_step };
    // More than u32::MAX points cannot be a real message (it would wrap in a C++ driver's arithmetic).
    let points = msg.width.checked_mul(msg.height).ok_or(overflow.clone())? as u64;
    let row_bytes = (msg.width as u64).checked_mul(msg.point_step as u64).ok_or(overflow.clone())?;
    if points > 0 && msg.point_step == 0 {
        return Err(CodecError::ZeroPointStep { points });
    }
    if (msg.row_step as u64) < row_bytes {
        return Err(CodecError::RowStepTooSmall {
            row_step: msg.row_step,
            width: msg.width,
            point_step: msg.point_step,
        });
    }
    let expected = (msg.row_step as u64).checked_mul(msg.height as u64).ok_or(overflow.clone())?;
    if msg.data.len() as u64 != expected {
        return Err(CodecError::DataLength {
            actual: msg.data.len(),
            expected,
            row_step: msg.row_step,
            height: msg.height,
        });
    }
    usize::try_from(points).map_err(|_| overflow)?;
    let layout = PointLayout { fields, point_step: msg.point_step as usize, is_bigendian: msg.is_bigendian };
    let grid = Grid {
        width: msg.width as usize,
        height: msg.height as usize,
        point_step: msg.point_step as usize,
        row_step: msg.row_step as usize,
    };
    Ok((layout, grid))
}

fn read_values<T: Scalar>(grid: &Grid, data: &[u8], slot: &FieldSlot, big_endian: bool) -> Vec<T> {
    let mut out = Vec::with_capacity(grid.points() * slot.count);
    let offset = slot.offset;
    // Row by row, so each `extend` sees an exact-size iterator (one row when the cloud is unorganised).
    for row in grid.rows(data) {
        let records = row.chunks_exact(grid.point_step);
        if slot.count == 1 {
            out.extend(records.map(|r| T::read(&r[offset..], big_endian)));
        } else {
            for record in records {
                out.extend((0..slot.count).map(|k| T::read(&record[offset + k * T::SIZE..], big_endian)));
            }
        }
    }
    out
}

fn read_column(grid: &Grid, data: &[u8], slot: &FieldSlot, big_endian: bool) -> Column {
    match slot.datatype {
        Datatype::I8 => Column::I8(read_values(grid, data, slot, big_endian)),
        Datatype::U8 => Column::U8(read_values(grid, data, slot, big_endian)),
        Datatype::I16 => Column::I16(read_values(grid, data, slot, big_endian)),
        Datatype::U16 => Column::U16(read_values(grid, data, slot, big_endian)),
        Datatype::I32 => Column::I32(read_values(grid, data, slot, big_endian)),
        Datatype::U32 => Column::U32(read_values(grid, data, slot, big_endian)),
        Datatype::F32 => Column::F32(read_values(grid, data, slot, big_endian)),
        Datatype::F64 => Column::F64(read_values(grid, data, slot, big_endian)),
    }
}

#[allow(clippy::unnecessary_cast)] // the macro casts every variant, f32 included
fn column_to_f32(column: Column) -> Vec<f32> {
    match column {
        Column::F32(v) => v,
        other => with_column!(&other, v => v.iter().map(|&x| x as f32).collect()),
    }
}

/// Decodes a PointCloud2. Points whose x, y or z is not finite are dropped (and counted in the report).
pub fn decode(msg: &PointCloud2) -> Result<(Cloud, DecodeReport), CodecError> {
    let (layout, grid) = validate(msg)?;
    let big = msg.is_bigendian;
    let coordinate =
        |axis: &str| column_to_f32(read_column(&grid, &msg.data, layout.field(axis).expect("validated"), big));
    let (xs, ys, zs) = (coordinate("x"), coordinate("y"), coordinate("z"));
    let xyz: Vec<[f32; 3]> = xs.iter().zip(&ys).zip(&zs).map(|((&x, &y), &z)| [x, y, z]).collect();
    let attributes: Vec<Attribute> = layout
        .fields
        .iter()
        .filter(|f| !matches!(f.name.as_str(), "x" | "y" | "z"))
        .map(|f| Attribute::new(f.name.clone(), f.count, read_column(&grid, &msg.data, f, big)))
        .collect();
    let organization =
        (grid.height > 1).then_some(Organization { height: grid.height, width: grid.width, row_step: grid.row_step });
    let point_time = infer_point_time(&attributes);
    let mut cloud = Cloud {
        frame_id: msg.header.frame_id.clone(),
        stamp: msg.header.stamp,
        xyz,
        attributes,
        layout,
        organization,
        point_time,
    };
    let valid = cloud.xyz.iter().filter(|p| p.iter().all(|c| c.is_finite())).count();
    let dropped_invalid = cloud.len() - valid;
    if dropped_invalid > 0 {
        let keep: Vec<usize> = (0..cloud.len()).filter(|&i| cloud.xyz[i].iter().all(|c| c.is_finite())).collect();
        cloud = cloud.select(&keep);
    } else if grid.height == 1 && grid.row_step != grid.width * grid.point_step {
        // A single row with trailing padding: keep its row_step so the message round-trips.
        cloud.organization = Some(Organization { height: 1, width: grid.width, row_step: grid.row_step });
    }
    Ok((cloud, DecodeReport { dropped_invalid }))
}

/// Finds the per-point time attribute and infers its unit and reference.
///
/// Integer fields are nanoseconds since the stamp (Ouster's `t`: uint32 ns). Floating-point fields are read by
/// the magnitude of their largest value: above 1e17 nanoseconds since the epoch, above 1e14 microseconds since
/// the epoch, above 1e8 seconds since the epoch (Hesai `timestamp`), above 1e6 nanoseconds since the stamp, above
/// 1e3 microseconds since the stamp, otherwise seconds since the stamp (Velodyne, Hesai and PandaSet `time`).
#[allow(clippy::unnecessary_cast)]
pub fn infer_point_time(attributes: &[Attribute]) -> Option<PointTime> {
    let attr = TIME_FIELD_NAMES.iter().find_map(|name| attributes.iter().find(|a| a.name == *name))?;
    let (unit, reference) = if attr.values.datatype().is_float() {
        let largest = with_column!(&attr.values, v => v.iter().map(|&x| (x as f64).abs()).filter(|x| x.is_finite())
            .fold(0.0f64, f64::max));
        match largest {
            m if m > 1e17 => (TimeUnit::Nanoseconds, TimeReference::Epoch),
            m if m > 1e14 => (TimeUnit::Microseconds, TimeReference::Epoch),
            m if m > 1e8 => (TimeUnit::Seconds, TimeReference::Epoch),
            m if m > 1e6 => (TimeUnit::Nanoseconds, TimeReference::Stamp),
            m if m > 1e3 => (TimeUnit::Microseconds, TimeReference::Stamp),
            _ => (TimeUnit::Seconds, TimeReference::Stamp),
        }
    } else {
        (TimeUnit::Nanoseconds, TimeReference::Stamp)
    };
    Some(PointTime { field: attr.name.clone(), unit, reference })
}

fn write_values<T: Scalar>(grid: &Grid, data: &mut [u8], slot: &FieldSlot, big_endian: bool, values: &[T]) {
    let offset = slot.offset;
    let per_row = grid.width * slot.count;
    for (row, values) in grid.rows_mut(data).zip(values.chunks(per_row.max(1))) {
        let records = row.chunks_exact_mut(grid.point_step);
        if slot.count == 1 {
            for (record, &v) in records.zip(values) {
                v.write(&mut record[offset..], big_endian);
            }
        } else {
            for (record, chunk) in records.zip(values.chunks_exact(slot.count)) {
                for (k, &v) in chunk.iter().enumerate() {
                    v.write(&mut record[offset + k * T::SIZE..], big_endian);
                }
            }
        }
    }
}

/// Writes `column` into the slot, converting when the column's type is not the slot's.
fn write_column(grid: &Grid, data: &mut [u8], slot: &FieldSlot, big_endian: bool, column: &Column) {
    let converted;
    let column = if column.datatype() == slot.datatype {
        column
    } else {
        let mut c = Column::zeros(slot.datatype, column.len());
        for i in 0..column.len() {
            c.set_f64(i, column.get_f64(i));
        }
        converted = c;
        &converted
    };
    with_column!(column, v => write_values(grid, data, slot, big_endian, v))
}

fn coordinate_column(cloud: &Cloud, axis: usize, datatype: Datatype) -> Column {
    let values: Vec<f32> = cloud.xyz.iter().map(|p| p[axis]).collect();
    if datatype == Datatype::F32 {
        return Column::F32(values);
    }
    let mut column = Column::zeros(datatype, values.len());
    for (i, &v) in values.iter().enumerate() {
        column.set_f64(i, v as f64);
    }
    column
}

/// Encodes a cloud in its own layout. Layout fields without a matching attribute are written as zeros.
pub fn encode(cloud: &Cloud) -> PointCloud2 {
    let layout = &cloud.layout;
    let n = cloud.len();
    let grid = match cloud.organization {
        Some(org) if org.height * org.width == n => {
            Grid { width: org.width, height: org.height, point_step: layout.point_step, row_step: org.row_step }
        }
        _ => Grid { width: n, height: 1, point_step: layout.point_step, row_step: n * layout.point_step },
    };
    let mut data = vec![0u8; grid.row_step * grid.height];
    if n > 0 && grid.point_step > 0 {
        for slot in &layout.fields {
            let column = match slot.name.as_str() {
                "x" => Some(coordinate_column(cloud, 0, slot.datatype)),
                "y" => Some(coordinate_column(cloud, 1, slot.datatype)),
                "z" => Some(coordinate_column(cloud, 2, slot.datatype)),
                _ => None,
            };
            match (&column, cloud.attribute(&slot.name)) {
                (Some(c), _) => write_column(&grid, &mut data, slot, layout.is_bigendian, c),
                (None, Some(a)) if a.count == slot.count && a.values.len() == n * a.count => {
                    write_column(&grid, &mut data, slot, layout.is_bigendian, &a.values)
                }
                _ => {}
            }
        }
    }
    PointCloud2 {
        header: Header { stamp: cloud.stamp, frame_id: cloud.frame_id.clone() },
        height: grid.height as u32,
        width: grid.width as u32,
        fields: layout
            .fields
            .iter()
            .map(|f| PointField {
                name: f.name.clone(),
                offset: f.offset as u32,
                datatype: f.datatype.code(),
                count: f.count as u32,
            })
            .collect(),
        is_bigendian: layout.is_bigendian,
        point_step: layout.point_step as u32,
        row_step: grid.row_step as u32,
        data,
        is_dense: true,
    }
}
