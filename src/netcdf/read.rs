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
/// `NC_DOUBLE` values are read bit for bit, `NC_FLOAT` values are widened. To read many records
/// of one file, open it once with [`Reader`].
///
/// # Errors
/// [`Error::Output`] if the file cannot be read, is not NetCDF-3 (NetCDF-4/HDF5 files are not
/// read), has no such variable, or the variable is not 2-D per record of floats or doubles.
pub fn read_field(
    path: impl AsRef<Path>,
    name: &str,
    record: Option<u64>,
) -> Result<Array2<f64>, Error> {
    Reader::open(path)?.field(name, record)
}

/// A NetCDF-3 file (classic or 64-bit offset) read into memory once, its header parsed: the
/// records of a run's `snapshots.nc` one after another.
///
/// ```no_run
/// use dunefield::netcdf::Reader;
///
/// let file = Reader::open("output/influx_field/snapshots.nc")?;
/// let times = file.series("time")?; // model time of each record, s
/// for (record, t) in times.iter().enumerate() {
///     let h = file.field("h", Some(record as u64))?; // (ny, nx), m
///     println!("t = {t} s: highest {} m", h.fold(f64::MIN, |a, &b| a.max(b)));
/// }
/// # Ok::<(), dunefield::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Reader {
    path: String,
    bytes: Vec<u8>,
    numrecs: u64,
    record_size: u64,
    vars: Vec<VarInfo>,
}

/// One variable of the header: its dimensions (name, length; a record dimension has length
/// 0), type, and where its data begin.
#[derive(Debug, Clone)]
struct VarInfo {
    name: String,
    dims: Vec<(String, u64)>,
    kind: u32,
    begin: u64,
    is_record: bool,
}

impl Reader {
    /// Reads the file at `path` and parses its header.
    ///
    /// # Errors
    /// [`Error::Output`] if the file cannot be read or is not NetCDF-3.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, Error> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| fail(path, e.to_string()))?;
        let (numrecs, record_size, vars) = header(&bytes).map_err(|r| fail(path, r))?;
        Ok(Reader {
            path: path.display().to_string(),
            bytes,
            numrecs,
            record_size,
            vars,
        })
    }

    /// The number of records (snapshots).
    pub fn records(&self) -> u64 {
        self.numrecs
    }

    fn fail(&self, reason: impl Into<String>) -> Error {
        Error::Output {
            path: self.path.clone(),
            reason: reason.into(),
        }
    }

    /// The variable `name`.
    fn var(&self, name: &str) -> Result<&VarInfo, Error> {
        self.vars
            .iter()
            .find(|v| v.name == name)
            .ok_or_else(|| self.fail(format!("no variable {name:?}")))
    }

    /// The byte where record `record` (`None`: the last) of `v` begins, and the size of one of
    /// its values.
    fn start(&self, v: &VarInfo, record: Option<u64>) -> Result<(u64, usize), Error> {
        let name = &v.name;
        let size = match v.kind {
            6 => 8,
            5 => 4,
            _ => return Err(self.fail(format!("variable {name:?} is not of floats or doubles"))),
        };
        if !v.is_record {
            return Ok((v.begin, size));
        }
        if self.numrecs == 0 {
            return Err(self.fail(format!("variable {name:?} has no records")));
        }
        let r = record.unwrap_or(self.numrecs - 1);
        if r >= self.numrecs {
            return Err(self.fail(format!(
                "record {r} of {name:?}: the file has {}",
                self.numrecs
            )));
        }
        Ok((v.begin + r * self.record_size, size))
    }

    /// `n` values of `size` bytes from byte `start`, as f64.
    fn values(&self, name: &str, start: u64, n: usize, size: usize) -> Result<Vec<f64>, Error> {
        let raw = usize::try_from(start)
            .ok()
            .and_then(|s| self.bytes.get(s..s.checked_add(n.checked_mul(size)?)?))
            .ok_or_else(|| self.fail(format!("variable {name:?} is truncated")))?;
        Ok(if size == 8 {
            raw.chunks_exact(8)
                .map(|c| f64::from_be_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                .collect()
        } else {
            raw.chunks_exact(4)
                .map(|c| f64::from(f32::from_be_bytes([c[0], c[1], c[2], c[3]])))
                .collect()
        })
    }

    /// The variable `name` as a `(ny, nx)` array, as [`read_field`].
    ///
    /// # Errors
    /// As [`read_field`].
    pub fn field(&self, name: &str, record: Option<u64>) -> Result<Array2<f64>, Error> {
        let v = self.var(name)?;
        let (start, size) = self.start(v, record)?;
        let shape: Vec<u64> = v
            .dims
            .iter()
            .skip(usize::from(v.is_record))
            .map(|d| d.1)
            .collect();
        let [ny, nx] = shape[..] else {
            let dims: Vec<&str> = v.dims.iter().map(|(n, _)| n.as_str()).collect();
            return Err(self.fail(format!(
                "variable {name:?} has dimensions {dims:?}, expected (y, x) or (time, y, x)"
            )));
        };
        let n = usize::try_from(ny * nx).map_err(|e| self.fail(e.to_string()))?;
        let values = self.values(name, start, n, size)?;
        Array2::from_shape_vec((ny as usize, nx as usize), values)
            .map_err(|e| self.fail(e.to_string()))
    }

    /// Every record of the scalar record variable `name` (such as `time`, s, or `u_star`).
    ///
    /// # Errors
    /// [`Error::Output`] if there is no such variable, or it is not a record variable of one
    /// float or double per record.
    pub fn series(&self, name: &str) -> Result<Vec<f64>, Error> {
        let v = self.var(name)?;
        if !(v.is_record && v.dims.len() == 1) {
            return Err(self.fail(format!("variable {name:?} is not one value per record")));
        }
        (0..self.numrecs)
            .map(|r| {
                let (start, size) = self.start(v, Some(r))?;
                Ok(self.values(name, start, 1, size)?[0])
            })
            .collect()
    }
}

/// The header of a NetCDF-3 file: the record count, the size of one record, the variables.
fn header(bytes: &[u8]) -> Result<(u64, u64, Vec<VarInfo>), String> {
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
    let mut vars = Vec::new();
    let mut record_size = 0u64;
    for _ in 0..nvars {
        let name = c.name()?;
        let nd = c.u32()?;
        let mut vdims = Vec::new();
        for _ in 0..nd {
            let d = c.u32()? as usize;
            vdims.push(dims.get(d).cloned().ok_or("a dimension id out of range")?);
        }
        c.skip_attrs()?;
        let kind = c.u32()?;
        let vsize = u64::from(c.u32()?);
        let begin = if wide { c.u64()? } else { u64::from(c.u32()?) };
        let is_record = vdims.first().is_some_and(|(_, len)| *len == 0);
        if is_record {
            record_size += vsize;
        }
        vars.push(VarInfo {
            name,
            dims: vdims,
            kind,
            begin,
            is_record,
        });
    }
    Ok((numrecs, record_size, vars))
}
