//! Reading one 2-D field back from a NetCDF-3 file (classic or 64-bit offset): an initial
//! surface from a previous run's snapshots, or from any NetCDF-3 file of (y, x) or
//! (time, y, x) doubles or floats.

use std::path::Path;

use ndarray::Array2;

use crate::error::Error;

fn fail(path: &Path, reason: impl Into<String>) -> Error {
    Error::Output {
        path: path.display().to_string(),
        reason: reason.into(),
    }
}

struct Bytes<'a> {
    b: &'a [u8],
    at: usize,
}

impl Bytes<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.b.len())
            .ok_or("the header is truncated")?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, String> {
        let s = self.take(4)?;
        Ok(u32::from_be_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn u64(&mut self) -> Result<u64, String> {
        let s = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        Ok(u64::from_be_bytes(a))
    }
    fn name(&mut self) -> Result<String, String> {
        let n = self.u32()? as usize;
        let s = self.take(n.div_ceil(4) * 4)?;
        Ok(String::from_utf8_lossy(&s[..n]).into_owned())
    }
    fn skip_attrs(&mut self) -> Result<(), String> {
        let _tag = self.u32()?;
        let n = self.u32()?;
        for _ in 0..n {
            self.name()?;
            let t = self.u32()?;
            let count = self.u32()? as usize;
            let size = type_size(t)?;
            self.take((count * size).div_ceil(4) * 4)?;
        }
        Ok(())
    }
}

fn type_size(t: u32) -> Result<usize, String> {
    match t {
        1 | 2 => Ok(1),
        3 => Ok(2),
        4 | 5 => Ok(4),
        6 => Ok(8),
        _ => Err(format!("unknown NetCDF type {t}")),
    }
}

/// Reads the variable `name` of the NetCDF-3 file at `path` as a `(ny, nx)` array: a 2-D
/// variable, or record `record` of a record variable `(time, y, x)` (`None`: the last record).
/// `NC_DOUBLE` values are read bit for bit, `NC_FLOAT` values are widened.
///
/// # Errors
/// [`Error::Output`] if the file cannot be read, is not NetCDF-3 (NetCDF-4/HDF5 files are not
/// read), has no such variable, or the variable is not 2-D per record of floats or doubles.
pub fn read_field(
    path: impl AsRef<Path>,
    name: &str,
    record: Option<u64>,
) -> Result<Array2<f64>, Error> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| fail(path, e.to_string()))?;
    parse(&bytes, name, record).map_err(|reason| fail(path, reason))
}

fn parse(bytes: &[u8], name: &str, record: Option<u64>) -> Result<Array2<f64>, String> {
    if bytes.len() < 8 || &bytes[..3] != b"CDF" || !matches!(bytes[3], 1 | 2) {
        return Err("not a NetCDF-3 file (classic or 64-bit offset)".into());
    }
    let wide = bytes[3] == 2;
    let mut c = Bytes { b: bytes, at: 4 };
    let numrecs = u64::from(c.u32()?);
    c.u32()?;
    let ndims = c.u32()?;
    let mut dims = Vec::new();
    for _ in 0..ndims {
        let n = c.name()?;
        dims.push((n, u64::from(c.u32()?)));
    }
    c.skip_attrs()?;
    c.u32()?;
    let nvars = c.u32()?;
    let mut found = None;
    let mut record_size = 0u64;
    for _ in 0..nvars {
        let vname = c.name()?;
        let nd = c.u32()?;
        let mut vdims = Vec::new();
        for _ in 0..nd {
            let d = c.u32()? as usize;
            vdims.push(dims.get(d).cloned().ok_or("a dimension id out of range")?);
        }
        c.skip_attrs()?;
        let t = c.u32()?;
        let vsize = u64::from(c.u32()?);
        let begin = if wide { c.u64()? } else { u64::from(c.u32()?) };
        let is_record = vdims.first().is_some_and(|(_, len)| *len == 0);
        if is_record {
            record_size += vsize;
        }
        if vname == name {
            found = Some((vdims, t, begin, is_record));
        }
    }
    let (vdims, t, begin, is_record) = found.ok_or_else(|| format!("no variable {name:?}"))?;
    let shape: Vec<u64> = vdims
        .iter()
        .skip(usize::from(is_record))
        .map(|(_, l)| *l)
        .collect();
    let [ny, nx] = shape[..] else {
        return Err(format!(
            "variable {name:?} has dimensions {:?}, expected (y, x) or (time, y, x)",
            vdims.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>()
        ));
    };
    let size = match t {
        6 => 8,
        5 => 4,
        _ => return Err(format!("variable {name:?} is not of floats or doubles")),
    };
    let start = if is_record {
        if numrecs == 0 {
            return Err(format!("variable {name:?} has no records"));
        }
        let r = record.unwrap_or(numrecs - 1);
        if r >= numrecs {
            return Err(format!("record {r} of {name:?}: the file has {numrecs}"));
        }
        begin + r * record_size
    } else {
        begin
    };
    let n = (ny * nx) as usize;
    let end = start as usize + n * size;
    let raw = bytes
        .get(start as usize..end)
        .ok_or_else(|| format!("variable {name:?} is truncated"))?;
    let values: Vec<f64> = if size == 8 {
        raw.chunks_exact(8)
            .map(|c| f64::from_be_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect()
    } else {
        raw.chunks_exact(4)
            .map(|c| f64::from(f32::from_be_bytes([c[0], c[1], c[2], c[3]])))
            .collect()
    };
    Array2::from_shape_vec((ny as usize, nx as usize), values).map_err(|e| e.to_string())
}
