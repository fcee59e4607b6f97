//! A small MATLAB Level 5 MAT-file writer (MathWorks, *MAT-File Format*, "Level 5 MAT-File
//! Format": a 128-byte header, then one `miMATRIX` data element per variable, every element
//! padded to 8 bytes; little-endian). Enough for a [`Table`]: one file holds
//!
//! - `data`: a 1×1 struct with one field per column (a column vector each);
//! - `units`: a 1×1 struct with the same fields, each the column's unit (char);
//! - `metadata`: a 1×1 struct of the file's key–value metadata (`driveby.seed` → `driveby_seed`).
//!
//! so MATLAB reads a table with `s = load('summary.mat'); T = struct2table(s.data);`.
//! Floats are `double` (a NULL is NaN: MATLAB's missing double), integers `int64` (a column
//! with a NULL becomes `double` with NaN), booleans `logical`, strings and integer lists cell
//! arrays (of char row vectors, and of `int64` row vectors). Field names longer than 63
//! characters or not valid MATLAB identifiers are not produced by driveby's tables.

use std::io::Write;

use super::Column;
use super::table::Table;

// Data types (MAT-File Format, Table 1-1).
const MI_INT8: u32 = 1;
const MI_UINT8: u32 = 2;
const MI_UINT16: u32 = 4;
const MI_INT32: u32 = 5;
const MI_UINT32: u32 = 6;
const MI_DOUBLE: u32 = 9;
const MI_INT64: u32 = 12;
const MI_MATRIX: u32 = 14;
// Array classes (Table 1-3).
const MX_CELL: u8 = 1;
const MX_STRUCT: u8 = 2;
const MX_CHAR: u8 = 4;
const MX_DOUBLE: u8 = 6;
const MX_UINT8: u8 = 9;
const MX_INT64: u8 = 14;
/// The logical flag of the array-flags word (bit 2 of its second byte).
const LOGICAL: u32 = 0x02 << 8;

/// One data element: tag (type, byte count) and the bytes, padded to 8.
fn element(out: &mut Vec<u8>, ty: u32, bytes: &[u8]) {
    out.extend_from_slice(&ty.to_le_bytes());
    out.extend_from_slice(&(bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(bytes);
    out.resize(out.len().next_multiple_of(8), 0);
}

/// An `miMATRIX` element: flags, dimensions, name, then `body` (the class's sub-elements).
fn matrix(out: &mut Vec<u8>, class: u8, flags: u32, dims: [usize; 2], name: &str, body: &[u8]) {
    let mut m = Vec::new();
    let f = u32::from(class) | flags;
    element(&mut m, MI_UINT32, &[f.to_le_bytes(), [0; 4]].concat());
    let d: Vec<u8> = dims
        .iter()
        .flat_map(|&n| (n as i32).to_le_bytes())
        .collect();
    element(&mut m, MI_INT32, &d);
    element(&mut m, MI_INT8, name.as_bytes());
    m.extend_from_slice(body);
    element(out, MI_MATRIX, &m);
}

fn doubles(out: &mut Vec<u8>, name: &str, v: &[f64], dims: [usize; 2]) {
    let mut b = Vec::new();
    element(
        &mut b,
        MI_DOUBLE,
        &bytes_of(v.iter().map(|x| x.to_le_bytes())),
    );
    matrix(out, MX_DOUBLE, 0, dims, name, &b);
}

fn int64s(out: &mut Vec<u8>, name: &str, v: &[i64], dims: [usize; 2]) {
    let mut b = Vec::new();
    element(
        &mut b,
        MI_INT64,
        &bytes_of(v.iter().map(|x| x.to_le_bytes())),
    );
    matrix(out, MX_INT64, 0, dims, name, &b);
}

fn chars(out: &mut Vec<u8>, name: &str, s: &str) {
    let units: Vec<u16> = s.encode_utf16().collect();
    let mut b = Vec::new();
    element(
        &mut b,
        MI_UINT16,
        &bytes_of(units.iter().map(|u| u.to_le_bytes())),
    );
    let dims = if units.is_empty() {
        [0, 0]
    } else {
        [1, units.len()]
    };
    matrix(out, MX_CHAR, 0, dims, name, &b);
}

fn bytes_of<const N: usize>(it: impl Iterator<Item = [u8; N]>) -> Vec<u8> {
    it.flatten().collect()
}

/// A column vector (n × 1) of the column's values, named `name`.
fn column(out: &mut Vec<u8>, name: &str, c: &Column) {
    let n = c.len();
    match c {
        Column::F64(v) => doubles(out, name, v, [n, 1]),
        Column::OptF64(v) => {
            let v: Vec<f64> = v.iter().map(|x| x.unwrap_or(f64::NAN)).collect();
            doubles(out, name, &v, [n, 1]);
        }
        Column::I64(v) => int64s(out, name, v, [n, 1]),
        Column::OptI64(v) => {
            let v: Vec<f64> = v.iter().map(|x| x.map_or(f64::NAN, |i| i as f64)).collect();
            doubles(out, name, &v, [n, 1]);
        }
        Column::Bool(v) => {
            let mut b = Vec::new();
            let bytes: Vec<u8> = v.iter().map(|&x| u8::from(x)).collect();
            element(&mut b, MI_UINT8, &bytes);
            matrix(out, MX_UINT8, LOGICAL, [n, 1], name, &b);
        }
        Column::Str(v) => {
            let mut b = Vec::new();
            for s in v {
                chars(&mut b, "", s);
            }
            matrix(out, MX_CELL, 0, [n, 1], name, &b);
        }
        Column::ListI64(v) => {
            let mut b = Vec::new();
            for row in v {
                int64s(&mut b, "", row, [1, row.len()]);
            }
            matrix(out, MX_CELL, 0, [n, 1], name, &b);
        }
    }
}

/// A 1×1 struct named `name` whose fields are written by `fields` (each unnamed).
fn structure(
    out: &mut Vec<u8>,
    name: &str,
    names: &[String],
    fields: impl Fn(&mut Vec<u8>, usize),
) {
    // Field-name length: the longest name plus its NUL, at least 32 (as MATLAB writes it).
    let len = names.iter().map(|n| n.len() + 1).max().unwrap_or(1).max(32);
    let mut b = Vec::new();
    element(&mut b, MI_INT32, &(len as i32).to_le_bytes());
    let mut packed = vec![0u8; len * names.len()];
    for (i, n) in names.iter().enumerate() {
        packed[i * len..i * len + n.len()].copy_from_slice(n.as_bytes());
    }
    element(&mut b, MI_INT8, &packed);
    for i in 0..names.len() {
        fields(&mut b, i);
    }
    matrix(out, MX_STRUCT, 0, [1, 1], name, &b);
}

/// A MATLAB identifier from a metadata key: every character not a letter, digit or `_`
/// becomes `_` (`driveby.seed` → `driveby_seed`).
pub fn identifier(key: &str) -> String {
    let s: String = key
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    s.chars().take(63).collect()
}

/// The table as a Level 5 MAT file (variables `data`, `units`, `metadata`; module docs).
///
/// # Errors
/// An I/O failure of `w`.
pub fn write_mat_to<W: Write>(table: &Table, mut w: W) -> std::io::Result<()> {
    let mut header = [b' '; 128];
    let text = format!(
        "MATLAB 5.0 MAT-file, Platform: driveby {}, written by driveby export",
        crate::VERSION
    );
    let n = text.len().min(116);
    header[..n].copy_from_slice(&text.as_bytes()[..n]);
    header[116..124].fill(0);
    // Version 0x0100, then the endian indicator 'MI' as a u16 (reads "IM" little-endian).
    header[124..126].copy_from_slice(&0x0100u16.to_le_bytes());
    header[126..128].copy_from_slice(b"IM");
    let mut out = header.to_vec();
    let names: Vec<String> = table.columns.iter().map(|(n, _)| identifier(n)).collect();
    structure(&mut out, "data", &names, |b, i| {
        column(b, "", &table.columns[i].1)
    });
    structure(&mut out, "units", &names, |b, i| {
        chars(
            b,
            "",
            super::units::unit_of(&table.columns[i].0).unwrap_or(""),
        )
    });
    let keys: Vec<String> = table.metadata.iter().map(|(k, _)| identifier(k)).collect();
    structure(&mut out, "metadata", &keys, |b, i| {
        chars(b, "", &table.metadata[i].1)
    });
    w.write_all(&out)?;
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_level_5_little_endian_and_elements_are_8_byte_aligned() {
        let t = Table::new()
            .with("pod", Column::F64(vec![0.5, 1.0]))
            .meta("driveby.version", "x");
        let mut buf = Vec::new();
        write_mat_to(&t, &mut buf).unwrap();
        assert!(buf.starts_with(b"MATLAB 5.0 MAT-file"));
        assert_eq!(&buf[124..128], &[0x00, 0x01, b'I', b'M']);
        assert_eq!(buf.len() % 8, 0);
        // The first element is an miMATRIX whose byte count spans to the next element.
        let ty = u32::from_le_bytes(buf[128..132].try_into().unwrap());
        let len = u32::from_le_bytes(buf[132..136].try_into().unwrap()) as usize;
        assert_eq!(ty, MI_MATRIX);
        assert_eq!(len % 8, 0);
        assert!(136 + len < buf.len());
        assert_eq!(identifier("driveby.study_sha256"), "driveby_study_sha256");
    }
}
