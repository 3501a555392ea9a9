//! Snapshots of the state as a CF-convention NetCDF file (NetCDF-3, 64-bit offset format),
//! written by a small writer of the crate's own: no C library, no dependency.
//!
//! The file has the dimensions `time` (unlimited), `y`, `x`, `x_face` (`nx + 1`) and `y_face`
//! (`ny + 1`), the coordinates `time` (s since the start of the run), `x`, `y`, `x_face`,
//! `y_face` (m, cell centres and faces), and one record per snapshot of
//!
//! | variable | dimensions | units | |
//! |---|---|---|---|
//! | `h` | time, y, x | m | surface of the sand |
//! | `ground` | time, y, x | m | non-erodible ground |
//! | `bubble` | time, y, x | 1 | separation bubble mask (0 or 1, a byte) |
//! | `tau_x`, `tau_y` | time, y, x | Pa | wind shear stress |
//! | `qx` | time, y, x_face | kg m-1 s-1 | mass flux through the x faces |
//! | `qy` | time, y_face, x | kg m-1 s-1 | mass flux through the y faces |
//! | `u_star` | time | m s-1 | shear velocity of the undisturbed wind |
//! | `steps` | time | 1 | steps taken |
//!
//! Values are stored as the state holds them (`f64`, bit for bit). The header is rewritten after
//! every record, so the file is complete after each snapshot; a run that is resumed from a
//! checkpoint reopens it with [`Snapshots::resume`], which drops the records written after the
//! checkpoint. xarray opens it with `xarray.open_dataset(path)`. [`read_field`] reads a field
//! back (a case's initial surface from a previous run's snapshot).
//!
//! ```no_run
//! use dunefield::netcdf::{Attribute, Snapshots};
//! use dunefield::surface::{BoundaryKind, Grid};
//! use dunefield::State;
//!
//! let grid = Grid::profile(64, 1.0, BoundaryKind::Periodic)?;
//! let state = State::flat(&grid, 0.5)?.with_hill(32.0, 0.0, 1.0, 6.0)?;
//! let attrs = [("title".to_string(), Attribute::Text("a hill".into()))];
//! let mut out = Snapshots::create("hill.nc", &grid, &attrs)?;
//! out.write(&state)?;
//! # Ok::<(), dunefield::Error>(())
//! ```

mod read;

pub use read::{Reader, read_field};

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use ndarray::Array2;

use crate::error::Error;
use crate::state::{Grid, State};

const NC_BYTE: u32 = 1;
const NC_CHAR: u32 = 2;
const NC_INT: u32 = 4;
const NC_DOUBLE: u32 = 6;
const NC_DIMENSION: u32 = 10;
const NC_VARIABLE: u32 = 11;
const NC_ATTRIBUTE: u32 = 12;
/// Bytes kept free after the header (the data starts at a multiple of this).
const HEADER_ROOM: u64 = 4096;

/// A NetCDF attribute value.
#[derive(Debug, Clone, PartialEq)]
pub enum Attribute {
    /// Text (`NC_CHAR`).
    Text(String),
    /// Numbers (`NC_DOUBLE`).
    Double(Vec<f64>),
    /// Integers (`NC_INT`).
    Int(Vec<i32>),
}

/// What a variable holds: the values written for it.
#[derive(Debug, Clone, Copy)]
enum Data {
    /// `n` coordinates `(i + shift) · d`, m (cell centres: shift ½; faces: 0).
    Coord { n: usize, d: f64, shift: f64 },
    /// One number per record.
    Scalar(fn(&State) -> f64),
    /// A field of the state per record (`f64`, row-major).
    Field(fn(&State) -> &Array2<f64>),
    /// A mask of the state per record (a byte 0 or 1 per cell).
    Mask(fn(&State) -> &Array2<bool>),
}

impl Data {
    /// `NC_DOUBLE` or `NC_BYTE`, and its size in bytes.
    fn kind(self) -> (u32, u64) {
        match self {
            Data::Mask(_) => (NC_BYTE, 1),
            _ => (NC_DOUBLE, 8),
        }
    }
}

/// One variable of the layout: its dimensions (indices into the dimension list), data,
/// attributes and, once laid out, its size and offset.
#[derive(Debug)]
struct Var {
    name: &'static str,
    dims: Vec<u32>,
    data: Data,
    attrs: Vec<(String, Attribute)>,
    /// Bytes of one record (record variables) or of the whole variable, padded to 4.
    vsize: u64,
    /// Offset of the variable's data in the file (of its slab in the first record, for record
    /// variables).
    begin: u64,
    record: bool,
}

fn text(s: &str) -> Attribute {
    Attribute::Text(s.to_string())
}

/// The dimension indices: time, y, x, x_face, y_face.
const TIME: u32 = 0;
const Y: u32 = 1;
const X: u32 = 2;
const X_FACE: u32 = 3;
const Y_FACE: u32 = 4;

/// The variables of a snapshot file on `grid`, in file order, with their CF attributes.
fn variables(grid: &Grid) -> Vec<Var> {
    let var = |name, dims: &[u32], data, attrs: Vec<(&str, Attribute)>| Var {
        name,
        dims: dims.to_vec(),
        data,
        attrs: attrs.into_iter().map(|(k, v)| (k.to_string(), v)).collect(),
        vsize: 0,
        begin: 0,
        record: dims.first() == Some(&TIME),
    };
    let coord = |name, dim, data, axis: Option<&str>, what: &str| {
        let mut attrs = vec![("units", text("m")), ("long_name", text(what))];
        attrs.extend(axis.map(|a| ("axis", text(a))));
        var(name, &[dim], data, attrs)
    };
    let (nx, ny, dx, dy) = (grid.nx(), grid.ny(), grid.dx(), grid.dy());
    let centres = |n, d| Data::Coord { n, d, shift: 0.5 };
    let faces = |n: usize, d| Data::Coord {
        n: n + 1,
        d,
        shift: 0.0,
    };
    let field = |name, dims: &[u32], data, units: &str, what: &str| {
        var(
            name,
            dims,
            data,
            vec![("units", text(units)), ("long_name", text(what))],
        )
    };
    vec![
        coord(
            "x",
            X,
            centres(nx, dx),
            Some("X"),
            "x of the cell centres (along the wind)",
        ),
        coord(
            "y",
            Y,
            centres(ny, dy),
            Some("Y"),
            "y of the cell centres (across the wind)",
        ),
        coord(
            "x_face",
            X_FACE,
            faces(nx, dx),
            None,
            "x of the cell faces normal to x",
        ),
        coord(
            "y_face",
            Y_FACE,
            faces(ny, dy),
            None,
            "y of the cell faces normal to y",
        ),
        var(
            "time",
            &[TIME],
            Data::Scalar(|s| s.time),
            vec![
                ("units", text("seconds since 1970-01-01 00:00:00")),
                ("calendar", text("proleptic_gregorian")),
                ("standard_name", text("time")),
                ("long_name", text("model time")),
                ("axis", text("T")),
                (
                    "comment",
                    text("model time from the start of the run; the reference date is arbitrary"),
                ),
            ],
        ),
        field(
            "steps",
            &[TIME],
            Data::Scalar(|s| s.steps as f64),
            "1",
            "steps taken since the start of the run",
        ),
        field(
            "u_star",
            &[TIME],
            Data::Scalar(|s| s.wind.u_star),
            "m s-1",
            "shear velocity of the undisturbed wind",
        ),
        field(
            "wind_direction",
            &[TIME],
            Data::Scalar(|s| s.wind.direction),
            "rad",
            "direction of the wind, counter-clockwise from +x",
        ),
        {
            let mut v = field(
                "h",
                &[TIME, Y, X],
                Data::Field(|s| &s.h),
                "m",
                "height of the sand surface",
            );
            v.attrs
                .push(("standard_name".into(), text("surface_altitude")));
            v
        },
        field(
            "ground",
            &[TIME, Y, X],
            Data::Field(|s| &s.ground),
            "m",
            "height of the non-erodible ground",
        ),
        var(
            "bubble",
            &[TIME, Y, X],
            Data::Mask(|s| &s.bubble),
            vec![
                ("units", text("1")),
                ("long_name", text("separation bubble mask")),
                ("flag_values", Attribute::Int(vec![0, 1])),
                ("flag_meanings", text("outside inside")),
            ],
        ),
        field(
            "tau_x",
            &[TIME, Y, X],
            Data::Field(|s| &s.tau_x),
            "Pa",
            "wind shear stress along x",
        ),
        field(
            "tau_y",
            &[TIME, Y, X],
            Data::Field(|s| &s.tau_y),
            "Pa",
            "wind shear stress along y",
        ),
        field(
            "qx",
            &[TIME, Y, X_FACE],
            Data::Field(|s| &s.qx),
            "kg m-1 s-1",
            "sand mass flux through the x faces",
        ),
        field(
            "qy",
            &[TIME, Y_FACE, X],
            Data::Field(|s| &s.qy),
            "kg m-1 s-1",
            "sand mass flux through the y faces",
        ),
    ]
}

/// Writes the values of `v` (of `state` for a record variable) and the zeros that pad them to
/// its size.
fn put(w: &mut impl Write, v: &Var, state: Option<&State>) -> std::io::Result<()> {
    let mut written = 0u64;
    let mut f64s = |w: &mut dyn Write, values: &mut dyn Iterator<Item = f64>| {
        for x in values {
            w.write_all(&x.to_be_bytes())?;
            written += 8;
        }
        Ok::<(), std::io::Error>(())
    };
    match (v.data, state) {
        (Data::Coord { n, d, shift }, _) => {
            f64s(w, &mut (0..n).map(|i| (i as f64 + shift) * d))?;
        }
        (Data::Scalar(get), Some(s)) => f64s(w, &mut std::iter::once(get(s)))?,
        (Data::Field(get), Some(s)) => f64s(w, &mut get(s).iter().copied())?,
        (Data::Mask(get), Some(s)) => {
            for &b in get(s) {
                w.write_all(&[u8::from(b)])?;
                written += 1;
            }
        }
        // A record variable is only written with a state.
        (_, None) => {}
    }
    let pad = v.vsize.saturating_sub(written) as usize;
    w.write_all(&[0u8; 3][..pad.min(3)])
}

fn pad4(n: u64) -> u64 {
    n.div_ceil(4) * 4
}

/// Big-endian encoder of the header.
struct Header(Vec<u8>);

impl Header {
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_be_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_be_bytes());
    }
    fn bytes_padded(&mut self, b: &[u8]) {
        self.0.extend_from_slice(b);
        let pad = pad4(b.len() as u64) as usize - b.len();
        self.0.extend(std::iter::repeat_n(0u8, pad));
    }
    fn name(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.bytes_padded(s.as_bytes());
    }
    fn attrs(&mut self, attrs: &[(String, Attribute)]) {
        if attrs.is_empty() {
            self.u32(0);
            self.u32(0);
            return;
        }
        self.u32(NC_ATTRIBUTE);
        self.u32(attrs.len() as u32);
        for (k, v) in attrs {
            self.name(k);
            match v {
                Attribute::Text(s) => {
                    self.u32(NC_CHAR);
                    self.u32(s.len() as u32);
                    self.bytes_padded(s.as_bytes());
                }
                Attribute::Double(x) => {
                    self.u32(NC_DOUBLE);
                    self.u32(x.len() as u32);
                    for v in x {
                        self.0.extend_from_slice(&v.to_be_bytes());
                    }
                }
                Attribute::Int(x) => {
                    self.u32(NC_INT);
                    self.u32(x.len() as u32);
                    for v in x {
                        self.0.extend_from_slice(&v.to_be_bytes());
                    }
                }
            }
        }
    }
}

/// Checks that `name` is a valid NetCDF name (a letter or `_`, then letters, digits and
/// `_.-+@`).
fn check_name(name: &str) -> Result<(), String> {
    let mut chars = name.chars();
    let first_ok = chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_');
    if first_ok && chars.all(|c| c.is_ascii_alphanumeric() || "_.-+@".contains(c)) {
        Ok(())
    } else {
        Err(format!("{name:?} is not a valid NetCDF attribute name"))
    }
}

/// The layout of a snapshot file: its header (with `numrecs = 0`), its variables with their
/// offsets, and where the records are.
#[derive(Debug)]
struct Layout {
    header: Vec<u8>,
    vars: Vec<Var>,
    /// Offset of the first record.
    records_begin: u64,
    /// Bytes of one record.
    record_size: u64,
}

impl Layout {
    /// The layout for `grid` with the global attributes `attrs` (after `Conventions` and
    /// `source`).
    fn new(grid: &Grid, attrs: &[(String, Attribute)]) -> Result<Layout, String> {
        let attrs = global_attrs(attrs);
        for (k, _) in &attrs {
            check_name(k)?;
        }
        let (nx, ny) = (grid.nx() as u64, grid.ny() as u64);
        let dims: [(&str, u64); 5] = [
            ("time", 0),
            ("y", ny),
            ("x", nx),
            ("x_face", nx + 1),
            ("y_face", ny + 1),
        ];
        let mut vars = variables(grid);
        for v in &mut vars {
            let n: u64 = v
                .dims
                .iter()
                .filter(|&&d| d != TIME)
                .map(|&d| dims[d as usize].1)
                .product();
            v.vsize = pad4(n * v.data.kind().1);
            if v.vsize > u64::from(u32::MAX) - 3 {
                return Err(format!(
                    "variable {} needs {} bytes per record, more than NetCDF-3 allows",
                    v.name, v.vsize
                ));
            }
        }
        // Two passes: the header's length depends only on the names and counts, not on the
        // offsets, which are fixed-width.
        let encode = |vars: &[Var]| {
            let mut h = Header(Vec::new());
            h.0.extend_from_slice(b"CDF\x02");
            h.u32(0);
            h.u32(NC_DIMENSION);
            h.u32(dims.len() as u32);
            for (name, len) in dims {
                h.name(name);
                h.u32(len as u32);
            }
            h.attrs(&attrs);
            h.u32(NC_VARIABLE);
            h.u32(vars.len() as u32);
            for v in vars {
                h.name(v.name);
                h.u32(v.dims.len() as u32);
                for &d in &v.dims {
                    h.u32(d);
                }
                h.attrs(&v.attrs);
                h.u32(v.data.kind().0);
                h.u32(v.vsize as u32);
                h.u64(v.begin);
            }
            h.0
        };
        // Room after the header, so that a resumed run can rewrite it with changed attributes
        // (a longer duration, say) without moving the data.
        let mut offset = (encode(&vars).len() as u64 + HEADER_ROOM).next_multiple_of(HEADER_ROOM);
        for v in vars.iter_mut().filter(|v| !v.record) {
            v.begin = offset;
            offset += v.vsize;
        }
        let records_begin = offset;
        for v in vars.iter_mut().filter(|v| v.record) {
            v.begin = offset;
            offset += v.vsize;
        }
        Ok(Layout {
            header: encode(&vars),
            records_begin,
            record_size: offset - records_begin,
            vars,
        })
    }

    /// The offset of the first data byte (the end of the header's room).
    fn data_begin(&self) -> u64 {
        self.vars.first().map_or(self.records_begin, |v| v.begin)
    }
}

/// A snapshot file being written: one record per [`Snapshots::write`].
#[derive(Debug)]
pub struct Snapshots {
    file: BufWriter<File>,
    path: PathBuf,
    nx: usize,
    ny: usize,
    layout: Layout,
    records: u32,
}

fn io(path: &Path, e: std::io::Error) -> Error {
    Error::Output {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

impl Snapshots {
    /// Creates (or truncates) `path` and writes the header and coordinates for `grid`, with the
    /// global attributes `attrs` (after `Conventions = "CF-1.8"` and `source`).
    ///
    /// # Errors
    /// [`Error::Output`] if the file cannot be written or an attribute name is not a valid
    /// NetCDF name.
    pub fn create(
        path: impl AsRef<Path>,
        grid: &Grid,
        attrs: &[(String, Attribute)],
    ) -> Result<Self, Error> {
        let path = path.as_ref();
        let layout = Layout::new(grid, attrs).map_err(|reason| Error::Output {
            path: path.display().to_string(),
            reason,
        })?;
        let file = File::create(path).map_err(|e| io(path, e))?;
        let mut file = BufWriter::new(file);
        let room = layout.data_begin() - layout.header.len() as u64;
        let mut head = || -> std::io::Result<()> {
            file.write_all(&layout.header)?;
            file.write_all(&vec![0u8; room as usize])?;
            for v in layout.vars.iter().filter(|v| !v.record) {
                put(&mut file, v, None)?;
            }
            Ok(())
        };
        head().map_err(|e| io(path, e))?;
        let mut out = Snapshots {
            file,
            path: path.to_path_buf(),
            nx: grid.nx(),
            ny: grid.ny(),
            layout,
            records: 0,
        };
        out.flush()?;
        Ok(out)
    }

    /// Reopens a file written by [`Snapshots::create`] with `grid` and the attributes
    /// `written`, keeps its records up to and including the model time `until` (s), drops the
    /// rest, and rewrites the header with the attributes `attrs`, so that a run resumed from a
    /// checkpoint at `until` continues it.
    ///
    /// # Errors
    /// [`Error::Output`] if the file cannot be read or written, its header is not the one
    /// `grid` and `written` give (a different grid, case or file), or `attrs` do not fit in the
    /// room the header keeps (4 KiB).
    pub fn resume(
        path: impl AsRef<Path>,
        grid: &Grid,
        written: &[(String, Attribute)],
        attrs: &[(String, Attribute)],
        until: f64,
    ) -> Result<Self, Error> {
        let path = path.as_ref();
        let fail = |reason: String| Error::Output {
            path: path.display().to_string(),
            reason,
        };
        let old = Layout::new(grid, written).map_err(fail)?;
        let layout = Layout::new(grid, attrs).map_err(fail)?;
        if old.data_begin() != layout.data_begin() {
            return Err(fail(
                "the changed attributes no longer fit in the header's room".into(),
            ));
        }
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(|e| io(path, e))?;
        let mut found = vec![0u8; old.header.len()];
        file.read_exact(&mut found).map_err(|e| io(path, e))?;
        if found[..4] != old.header[..4] || found[8..] != old.header[8..] {
            return Err(fail(
                "its header is not the one this case writes (a different grid or case)".into(),
            ));
        }
        let stored = u32::from_be_bytes([found[4], found[5], found[6], found[7]]);
        let time = layout
            .vars
            .iter()
            .find(|v| v.name == "time")
            .map_or(0, |v| v.begin);
        let mut keep = 0u32;
        for r in 0..stored {
            file.seek(SeekFrom::Start(time + u64::from(r) * layout.record_size))
                .map_err(|e| io(path, e))?;
            let mut b = [0u8; 8];
            file.read_exact(&mut b).map_err(|e| io(path, e))?;
            if f64::from_be_bytes(b) > until {
                break;
            }
            keep = r + 1;
        }
        file.set_len(layout.records_begin + u64::from(keep) * layout.record_size)
            .map_err(|e| io(path, e))?;
        file.seek(SeekFrom::Start(0)).map_err(|e| io(path, e))?;
        file.write_all(&layout.header).map_err(|e| io(path, e))?;
        let mut out = Snapshots {
            file: BufWriter::new(file),
            path: path.to_path_buf(),
            nx: grid.nx(),
            ny: grid.ny(),
            layout,
            records: keep,
        };
        out.flush()?;
        Ok(out)
    }

    /// Records written so far.
    pub fn records(&self) -> u32 {
        self.records
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends `state` as one record and rewrites the record count.
    ///
    /// # Errors
    /// [`Error::Output`] if the file cannot be written; [`Error::GridMismatch`] if `state` is
    /// on another grid.
    pub fn write(&mut self, state: &State) -> Result<(), Error> {
        let g = state.grid();
        if (g.nx(), g.ny()) != (self.nx, self.ny) {
            return Err(Error::GridMismatch {
                expected: format!("{} x {}", self.nx, self.ny),
                found: format!("{} x {}", g.nx(), g.ny()),
            });
        }
        let Snapshots {
            file, path, layout, ..
        } = self;
        let at = layout.records_begin + u64::from(self.records) * layout.record_size;
        let mut record = || -> std::io::Result<()> {
            file.seek(SeekFrom::Start(at))?;
            for v in layout.vars.iter().filter(|v| v.record) {
                put(file, v, Some(state))?;
            }
            Ok(())
        };
        record().map_err(|e| io(path, e))?;
        self.records += 1;
        self.flush()
    }

    /// Writes the record count into the header and flushes the file to the operating system.
    fn flush(&mut self) -> Result<(), Error> {
        let Snapshots {
            file,
            path,
            records,
            ..
        } = self;
        let mut go = || -> std::io::Result<()> {
            file.seek(SeekFrom::Start(4))?;
            file.write_all(&records.to_be_bytes())?;
            file.flush()
        };
        go().map_err(|e| io(path, e))
    }
}

fn global_attrs(attrs: &[(String, Attribute)]) -> Vec<(String, Attribute)> {
    let mut all = vec![
        ("Conventions".to_string(), text("CF-1.8")),
        (
            "source".to_string(),
            text(concat!("dunefield ", env!("CARGO_PKG_VERSION"))),
        ),
    ];
    all.extend(attrs.iter().cloned());
    all
}
