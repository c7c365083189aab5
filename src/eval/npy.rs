//! Reading NumPy `.npy` arrays of float32 (format versions 1–3, C order, little-endian), as the DHB data ships,
//! and writing point sets as `[N, 3]` float32 `.npy` (version 1.0) for inspection in NumPy.

use std::path::Path;

/// Why an `.npy` file could not be read as the expected array.
#[derive(Debug, thiserror::Error)]
pub enum NpyError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: not a NumPy .npy file ({reason})")]
    Format { path: String, reason: String },
    #[error("{path}: dtype {dtype} is not little-endian float32 ('<f4')")]
    Dtype { path: String, dtype: String },
    #[error("{path}: shape {shape:?} is not {expected}")]
    Shape { path: String, shape: Vec<usize>, expected: String },
}

/// A float32 array: its shape and its values in C order.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    pub shape: Vec<usize>,
    pub values: Vec<f32>,
}

fn header_value<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let start = header.find(&format!("'{key}'"))? + key.len() + 2;
    let rest = header[start..].trim_start().strip_prefix(':')?.trim_start();
    let end = if rest.starts_with('(') { rest.find(')')? + 1 } else { rest.find([',', '}'])? };
    Some(rest[..end].trim())
}

/// Writes `points` as a `[N, 3]` little-endian float32 `.npy` file (format 1.0).
pub fn write_points(path: &Path, points: &[[f32; 3]]) -> std::io::Result<()> {
    let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, 3), }}", points.len());
    // Magic (6) + version (2) + header length (2) + header, padded with spaces to a multiple of 64, then '\n'.
    let unpadded = 10 + dict.len() + 1;
    let header = format!("{dict}{}\n", " ".repeat(unpadded.next_multiple_of(64) - unpadded));
    let mut bytes = Vec::with_capacity(10 + header.len() + points.len() * 12);
    bytes.extend_from_slice(b"\x93NUMPY\x01\x00");
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for p in points {
        for v in p {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    std::fs::write(path, bytes)
}

/// Reads a float32 `.npy` file.
pub fn read_f32(path: &Path) -> Result<NpyArray, NpyError> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| NpyError::Io { path: name.clone(), source })?;
    let format = |reason: &str| NpyError::Format { path: name.clone(), reason: reason.to_string() };
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(format("missing the \\x93NUMPY magic"));
    }
    let (header_len, header_start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize, 12),
        v => return Err(format(&format!("unsupported format version {v}"))),
    };
    let data_start = header_start + header_len;
    let header = bytes.get(header_start..data_start).ok_or_else(|| format("header runs past the end"))?;
    let header = std::str::from_utf8(header).map_err(|_| format("header is not text"))?;
    let dtype = header_value(header, "descr").ok_or_else(|| format("no descr"))?.trim_matches(['\'', '"']);
    if dtype != "<f4" {
        return Err(NpyError::Dtype { path: name, dtype: dtype.to_string() });
    }
    if header_value(header, "fortran_order") != Some("False") {
        return Err(format("Fortran-ordered arrays are not supported"));
    }
    let shape_text = header_value(header, "shape").ok_or_else(|| format("no shape"))?;
    let shape: Vec<usize> = shape_text
        .trim_matches(['(', ')'])
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().map_err(|_| format("bad shape")))
        .collect::<Result<_, _>>()?;
    let count: usize = shape.iter().product();
    let data = &bytes[data_start..];
    if data.len() != count * 4 {
        return Err(format(&format!("{} data bytes for shape {shape:?} ({} expected)", data.len(), count * 4)));
    }
    let values = data.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
    Ok(NpyArray { shape, values })
}

/// Reads a `[frames, points, 3]` float32 array as one point list per frame.
pub fn read_point_sequence(path: &Path) -> Result<Vec<Vec<[f32; 3]>>, NpyError> {
    let array = read_f32(path)?;
    if array.shape.len() != 3 || array.shape[2] != 3 || array.shape[1] == 0 {
        return Err(NpyError::Shape {
            path: path.display().to_string(),
            shape: array.shape,
            expected: "[frames, points, 3]".into(),
        });
    }
    let per_frame = array.shape[1] * 3;
    Ok(array.values.chunks_exact(per_frame).map(|f| f.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect()).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn npy(descr: &str, shape: &str, values: &[f32]) -> Vec<u8> {
        let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        for v in values {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out
    }

    #[test]
    fn reads_a_point_sequence_and_rejects_wrong_dtype_and_shape() {
        let dir = tempfile::tempdir().unwrap();
        let good = dir.path().join("good.npy");
        std::fs::write(&good, npy("<f4", "(2, 1, 3)", &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0])).unwrap();
        assert_eq!(read_point_sequence(&good).unwrap(), vec![vec![[1.0, 2.0, 3.0]], vec![[4.0, 5.0, 6.0]]]);

        let f8 = dir.path().join("f8.npy");
        std::fs::write(&f8, npy("<f8", "(1, 1, 3)", &[0.0; 6])).unwrap();
        assert!(matches!(read_point_sequence(&f8), Err(NpyError::Dtype { .. })));

        let flat = dir.path().join("flat.npy");
        std::fs::write(&flat, npy("<f4", "(2, 3)", &[0.0; 6])).unwrap();
        let err = read_point_sequence(&flat).unwrap_err();
        assert!(err.to_string().contains("[frames, points, 3]"), "{err}");

        let short = dir.path().join("short.npy");
        std::fs::write(&short, npy("<f4", "(2, 1, 3)", &[0.0; 5])).unwrap();
        assert!(matches!(read_point_sequence(&short), Err(NpyError::Format { .. })));
    }

    #[test]
    fn reads_the_shared_dhb_swing_file() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/dhb-swing/swing.npy");
        let frames = read_point_sequence(&path).unwrap();
        assert_eq!((frames.len(), frames[0].len()), (150, 1024));
        assert!(frames.iter().flatten().all(|p| p.iter().all(|c| c.is_finite() && c.abs() < 10.0)));
    }

    #[test]
    fn written_points_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.npy");
        let points = [[1.0, -2.5, 3.25], [0.0, 1e-3, 7.0]];
        write_points(&path, &points).unwrap();
        let array = read_f32(&path).unwrap();
        assert_eq!(array.shape, vec![2, 3]);
        assert_eq!(array.values, vec![1.0, -2.5, 3.25, 0.0, 1e-3, 7.0]);
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!((10 + u16::from_le_bytes([bytes[8], bytes[9]]) as usize) % 64, 0, "header aligned to 64");
    }
}
