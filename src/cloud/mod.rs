//! `Cloud`: the point cloud every part of the engine works on — xyz as `f32`, every other PointField as a typed
//! attribute column keyed by its name, the per-point capture time (if the layout has one), frame and stamp — plus
//! the `PointCloud2` codec, point sampling, and the k-d tree nearest-neighbour index that ICP, the losses,
//! blending, outlier removal and the metrics share.
//!
//! A `Cloud` remembers the byte layout it was decoded from (`PointLayout`), so a synthetic sweep built from it is
//! encoded back with exactly the sensor's fields, offsets, datatypes and endianness.

pub mod buckets;
pub mod codec;
pub mod kd_tree;
pub mod message;
pub mod neighbors;
pub mod sampling;
pub mod voxel_ids;
pub mod voxel_key;

pub use codec::{decode, encode, CodecError, DecodeReport};
pub use message::{Header, PointCloud2, PointField, Time};
pub use neighbors::{KNearest, Nearest, NearestNeighbors};

/// The eight `sensor_msgs/PointField` datatypes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Datatype {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Datatype {
    pub const ALL: [Datatype; 8] = [
        Datatype::I8,
        Datatype::U8,
        Datatype::I16,
        Datatype::U16,
        Datatype::I32,
        Datatype::U32,
        Datatype::F32,
        Datatype::F64,
    ];

    /// The PointField constant (`INT8 = 1` … `FLOAT64 = 8`).
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.get((code as usize).wrapping_sub(1)).copied()
    }

    pub fn code(self) -> u8 {
        self as u8 + 1
    }

    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            Datatype::I8 | Datatype::U8 => 1,
            Datatype::I16 | Datatype::U16 => 2,
            Datatype::I32 | Datatype::U32 | Datatype::F32 => 4,
            Datatype::F64 => 8,
        }
    }

    pub fn is_float(self) -> bool {
        matches!(self, Datatype::F32 | Datatype::F64)
    }
}

/// A typed column of attribute values: `count` values per point, point-major.
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    I8(Vec<i8>),
    U8(Vec<u8>),
    I16(Vec<i16>),
    U16(Vec<u16>),
    I32(Vec<i32>),
    U32(Vec<u32>),
    F32(Vec<f32>),
    F64(Vec<f64>),
}

/// Applies `$body` to the inner vector of a `Column`, whatever its element type.
macro_rules! with_column {
    ($column:expr, $v:ident => $body:expr) => {
        match $column {
            Column::I8($v) => $body,
            Column::U8($v) => $body,
            Column::I16($v) => $body,
            Column::U16($v) => $body,
            Column::I32($v) => $body,
            Column::U32($v) => $body,
            Column::F32($v) => $body,
            Column::F64($v) => $body,
        }
    };
}

/// Like `with_column!`, but rebuilds a column of the same variant from the expression's vector.
macro_rules! map_column {
    ($column:expr, $v:ident => $body:expr) => {
        match $column {
            Column::I8($v) => Column::I8($body),
            Column::U8($v) => Column::U8($body),
            Column::I16($v) => Column::I16($body),
            Column::U16($v) => Column::U16($body),
            Column::I32($v) => Column::I32($body),
            Column::U32($v) => Column::U32($body),
            Column::F32($v) => Column::F32($body),
            Column::F64($v) => Column::F64($body),
        }
    };
}
pub(crate) use with_column;

impl Column {
    /// A zero-filled column of `len` values.
    pub fn zeros(datatype: Datatype, len: usize) -> Self {
        match datatype {
            Datatype::I8 => Column::I8(vec![0; len]),
            Datatype::U8 => Column::U8(vec![0; len]),
            Datatype::I16 => Column::I16(vec![0; len]),
            Datatype::U16 => Column::U16(vec![0; len]),
            Datatype::I32 => Column::I32(vec![0; len]),
            Datatype::U32 => Column::U32(vec![0; len]),
            Datatype::F32 => Column::F32(vec![0.0; len]),
            Datatype::F64 => Column::F64(vec![0.0; len]),
        }
    }

    pub fn datatype(&self) -> Datatype {
        match self {
            Column::I8(_) => Datatype::I8,
            Column::U8(_) => Datatype::U8,
            Column::I16(_) => Datatype::I16,
            Column::U16(_) => Datatype::U16,
            Column::I32(_) => Datatype::I32,
            Column::U32(_) => Datatype::U32,
            Column::F32(_) => Datatype::F32,
            Column::F64(_) => Datatype::F64,
        }
    }

    /// Number of values (points × count).
    pub fn len(&self) -> usize {
        with_column!(self, v => v.len())
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Value `i` widened to `f64`.
    #[allow(clippy::unnecessary_cast)] // the macro casts every variant, f64 included
    pub fn get_f64(&self, i: usize) -> f64 {
        with_column!(self, v => v[i] as f64)
    }

    /// Every value widened to `f64`.
    #[allow(clippy::unnecessary_cast)]
    pub fn to_f64(&self) -> Vec<f64> {
        with_column!(self, v => v.iter().map(|&x| x as f64).collect())
    }

    /// Overwrites value `i` from an `f64`, rounding and saturating for integer columns.
    pub fn set_f64(&mut self, i: usize, value: f64) {
        match self {
            Column::I8(v) => v[i] = value.round() as i8,
            Column::U8(v) => v[i] = value.round() as u8,
            Column::I16(v) => v[i] = value.round() as i16,
            Column::U16(v) => v[i] = value.round() as u16,
            Column::I32(v) => v[i] = value.round() as i32,
            Column::U32(v) => v[i] = value.round() as u32,
            Column::F32(v) => v[i] = value as f32,
            Column::F64(v) => v[i] = value,
        }
    }

    /// Appends another column of the same type (values of another type are converted).
    pub fn extend_from(&mut self, other: &Column) {
        macro_rules! extend {
            ($($variant:ident),*) => {
                match (&mut *self, other) {
                    $((Column::$variant(a), Column::$variant(b)) => a.extend_from_slice(b),)*
                    (this, other) => {
                        let start = this.len();
                        let mut widened = Column::zeros(this.datatype(), start + other.len());
                        for i in 0..start {
                            widened.set_f64(i, this.get_f64(i));
                        }
                        for i in 0..other.len() {
                            widened.set_f64(start + i, other.get_f64(i));
                        }
                        *this = widened;
                    }
                }
            };
        }
        extend!(I8, U8, I16, U16, I32, U32, F32, F64);
    }

    /// The values of the points `indices`, `count` values per point.
    pub fn gather(&self, indices: &[usize], count: usize) -> Column {
        map_column!(self, v => {
            let mut out = Vec::with_capacity(indices.len() * count);
            for &i in indices {
                out.extend_from_slice(&v[i * count..(i + 1) * count]);
            }
            out
        })
    }
}

/// One non-coordinate PointField of every point.
#[derive(Debug, Clone, PartialEq)]
pub struct Attribute {
    pub name: String,
    /// Values per point (the PointField's `count`).
    pub count: usize,
    pub values: Column,
}

impl Attribute {
    pub fn new(name: impl Into<String>, count: usize, values: Column) -> Self {
        Self { name: name.into(), count, values }
    }
}

/// Where one field lies in a point record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldSlot {
    pub name: String,
    pub offset: usize,
    pub datatype: Datatype,
    pub count: usize,
}

/// The byte layout of one point record, as a PointCloud2 describes it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PointLayout {
    pub fields: Vec<FieldSlot>,
    pub point_step: usize,
    pub is_bigendian: bool,
}

impl PointLayout {
    /// A little-endian layout with the given fields packed back to back in order (no padding).
    pub fn packed(fields: &[(&str, Datatype, usize)]) -> Self {
        let mut offset = 0;
        let fields = fields
            .iter()
            .map(|&(name, datatype, count)| {
                let slot = FieldSlot { name: name.to_string(), offset, datatype, count };
                offset += datatype.size() * count;
                slot
            })
            .collect();
        Self { fields, point_step: offset, is_bigendian: false }
    }

    pub fn field(&self, name: &str) -> Option<&FieldSlot> {
        self.fields.iter().find(|f| f.name == name)
    }
}

/// The grid of an organised cloud (`height > 1`), kept only while every point of the grid is present.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Organization {
    pub height: usize,
    pub width: usize,
    pub row_step: usize,
}

/// Unit of a per-point time field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeUnit {
    Seconds,
    Microseconds,
    Nanoseconds,
}

impl TimeUnit {
    pub fn seconds_per_unit(self) -> f64 {
        match self {
            TimeUnit::Seconds => 1.0,
            TimeUnit::Microseconds => 1e-6,
            TimeUnit::Nanoseconds => 1e-9,
        }
    }
}

/// What a per-point time value counts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeReference {
    /// Offset from `header.stamp` (Velodyne, Ouster, Hesai `time`, PandaSet).
    Stamp,
    /// Time since the epoch (some Hesai and Livox drivers' `timestamp`).
    Epoch,
}

/// Which attribute holds the per-point capture time, and how to read it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PointTime {
    pub field: String,
    pub unit: TimeUnit,
    pub reference: TimeReference,
}

/// The names drivers use for a per-point time field, in order of preference.
pub const TIME_FIELD_NAMES: [&str; 4] = ["time", "t", "timestamp", "time_stamp"];

/// A point cloud: coordinates, attribute columns, per-point time, frame and stamp, and the layout to encode it in.
#[derive(Debug, Clone, PartialEq)]
pub struct Cloud {
    pub frame_id: String,
    pub stamp: Time,
    pub xyz: Vec<[f32; 3]>,
    /// Every layout field other than x, y, z, in layout order.
    pub attributes: Vec<Attribute>,
    pub layout: PointLayout,
    pub organization: Option<Organization>,
    pub point_time: Option<PointTime>,
}

impl Cloud {
    /// A cloud of bare coordinates in a packed little-endian `x y z` float32 layout.
    pub fn from_xyz(frame_id: impl Into<String>, stamp: Time, xyz: Vec<[f32; 3]>) -> Self {
        Self {
            frame_id: frame_id.into(),
            stamp,
            xyz,
            attributes: Vec::new(),
            layout: PointLayout::packed(&[("x", Datatype::F32, 1), ("y", Datatype::F32, 1), ("z", Datatype::F32, 1)]),
            organization: None,
            point_time: None,
        }
    }

    /// A cloud with float32 `x y z` followed by `attributes`, packed in a little-endian layout.
    pub fn from_columns(
        frame_id: impl Into<String>,
        stamp: Time,
        xyz: Vec<[f32; 3]>,
        attributes: Vec<Attribute>,
        point_time: Option<PointTime>,
    ) -> Self {
        let mut fields = vec![("x", Datatype::F32, 1), ("y", Datatype::F32, 1), ("z", Datatype::F32, 1)];
        fields.extend(attributes.iter().map(|a| (a.name.as_str(), a.values.datatype(), a.count)));
        let layout = PointLayout::packed(&fields);
        Self { frame_id: frame_id.into(), stamp, xyz, attributes, layout, organization: None, point_time }
    }

    pub fn len(&self) -> usize {
        self.xyz.len()
    }

    pub fn is_empty(&self) -> bool {
        self.xyz.is_empty()
    }

    pub fn attribute(&self, name: &str) -> Option<&Attribute> {
        self.attributes.iter().find(|a| a.name == name)
    }

    pub fn attribute_mut(&mut self, name: &str) -> Option<&mut Attribute> {
        self.attributes.iter_mut().find(|a| a.name == name)
    }

    /// Per-point capture times in seconds relative to `stamp`, if the layout has a time field.
    pub fn relative_times(&self) -> Option<Vec<f64>> {
        let pt = self.point_time.as_ref()?;
        let attr = self.attribute(&pt.field)?;
        let scale = pt.unit.seconds_per_unit();
        let offset = match pt.reference {
            TimeReference::Stamp => 0.0,
            TimeReference::Epoch => self.stamp.as_secs_f64(),
        };
        Some((0..self.len()).map(|i| attr.values.get_f64(i * attr.count) * scale - offset).collect())
    }

    /// Writes per-point capture times (seconds relative to `stamp`) into the time field, in its own unit.
    /// Does nothing if the layout has no time field.
    pub fn set_relative_times(&mut self, times: &[f64]) {
        assert_eq!(times.len(), self.len(), "one time per point");
        let Some(pt) = self.point_time.clone() else { return };
        let stamp = self.stamp.as_secs_f64();
        let Some(attr) = self.attribute_mut(&pt.field) else { return };
        let per_unit = 1.0 / pt.unit.seconds_per_unit();
        for (i, &t) in times.iter().enumerate() {
            let absolute = match pt.reference {
                TimeReference::Stamp => t,
                TimeReference::Epoch => stamp + t,
            };
            attr.values.set_f64(i * attr.count, absolute * per_unit);
        }
    }

    /// The points `indices` (in that order, repeats allowed) with all their attributes; the grid is dropped.
    pub fn select(&self, indices: &[usize]) -> Cloud {
        Cloud {
            frame_id: self.frame_id.clone(),
            stamp: self.stamp,
            xyz: indices.iter().map(|&i| self.xyz[i]).collect(),
            attributes: self
                .attributes
                .iter()
                .map(|a| Attribute::new(a.name.clone(), a.count, a.values.gather(indices, a.count)))
                .collect(),
            layout: self.layout.clone(),
            organization: None,
            point_time: self.point_time.clone(),
        }
    }

    /// Appends the points of `other` (same layout; attributes matched by name, missing ones zero-filled).
    /// The grid is dropped.
    pub fn append(&mut self, other: &Cloud) {
        let n_other = other.len();
        self.xyz.extend_from_slice(&other.xyz);
        for attr in &mut self.attributes {
            match other.attributes.iter().find(|a| a.name == attr.name && a.count == attr.count) {
                Some(o) => attr.values.extend_from(&o.values),
                None => attr.values.extend_from(&Column::zeros(attr.values.datatype(), n_other * attr.count)),
            }
        }
        self.organization = None;
    }

    /// A cloud in this cloud's layout whose point `k` is at `xyz[k]` and carries the attributes of this
    /// cloud's point `source[k]` (how a warped or synthetic sweep inherits intensity, ring, …).
    pub fn with_points(&self, xyz: Vec<[f32; 3]>, source: &[usize]) -> Cloud {
        assert_eq!(xyz.len(), source.len(), "one source index per point");
        let mut out = self.select(source);
        out.xyz = xyz;
        out
    }
}
