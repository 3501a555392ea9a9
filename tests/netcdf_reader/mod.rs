//! A minimal reader of NetCDF-3 classic and 64-bit-offset files, written from the format's
//! specification (not from the crate's writer), for the tests to read outputs back.

use std::path::Path;

#[derive(Debug, Clone)]
pub enum Value {
    Text(String),
    Doubles(Vec<f64>),
    Ints(Vec<i32>),
    Other,
}

#[derive(Debug)]
pub struct Var {
    pub name: String,
    pub dims: Vec<usize>,
    pub attrs: Vec<(String, Value)>,
    pub nc_type: u32,
    pub vsize: u64,
    pub begin: u64,
}

#[derive(Debug)]
pub struct NcFile {
    bytes: Vec<u8>,
    pub numrecs: u32,
    pub dims: Vec<(String, u64)>,
    pub attrs: Vec<(String, Value)>,
    pub vars: Vec<Var>,
}

struct Cursor<'a> {
    b: &'a [u8],
    at: usize,
}

impl Cursor<'_> {
    fn u32(&mut self) -> u32 {
        let v = u32::from_be_bytes(self.b[self.at..self.at + 4].try_into().unwrap());
        self.at += 4;
        v
    }
    fn u64(&mut self) -> u64 {
        let v = u64::from_be_bytes(self.b[self.at..self.at + 8].try_into().unwrap());
        self.at += 8;
        v
    }
    fn padded(&mut self, n: usize) -> &[u8] {
        let s = &self.b[self.at..self.at + n];
        self.at += n.div_ceil(4) * 4;
        s
    }
    fn name(&mut self) -> String {
        let n = self.u32() as usize;
        String::from_utf8(self.padded(n).to_vec()).unwrap()
    }
    fn attrs(&mut self) -> Vec<(String, Value)> {
        let tag = self.u32();
        let n = self.u32();
        assert!(tag == 12 || (tag == 0 && n == 0), "attribute tag {tag}");
        (0..n)
            .map(|_| {
                let name = self.name();
                let t = self.u32();
                let n = self.u32() as usize;
                let size = [0, 1, 1, 2, 4, 4, 8][t as usize];
                let raw = self.padded(n * size).to_vec();
                let v = match t {
                    2 => Value::Text(String::from_utf8(raw).unwrap()),
                    6 => Value::Doubles(
                        raw.chunks(8)
                            .map(|c| f64::from_be_bytes(c.try_into().unwrap()))
                            .collect(),
                    ),
                    4 => Value::Ints(
                        raw.chunks(4)
                            .map(|c| i32::from_be_bytes(c.try_into().unwrap()))
                            .collect(),
                    ),
                    _ => Value::Other,
                };
                (name, v)
            })
            .collect()
    }
}

impl NcFile {
    pub fn open(path: &Path) -> std::io::Result<NcFile> {
        let bytes = std::fs::read(path)?;
        assert_eq!(&bytes[..3], b"CDF");
        let version = bytes[3];
        assert!(version == 1 || version == 2, "version {version}");
        let mut c = Cursor { b: &bytes, at: 4 };
        let numrecs = c.u32();
        let tag = c.u32();
        let n = c.u32();
        assert!(tag == 10 || (tag == 0 && n == 0));
        let dims = (0..n)
            .map(|_| {
                let name = c.name();
                (name, u64::from(c.u32()))
            })
            .collect();
        let attrs = c.attrs();
        let tag = c.u32();
        let n = c.u32();
        assert!(tag == 11 || (tag == 0 && n == 0));
        let vars = (0..n)
            .map(|_| {
                let name = c.name();
                let nd = c.u32();
                let dims = (0..nd).map(|_| c.u32() as usize).collect();
                let attrs = c.attrs();
                let nc_type = c.u32();
                let vsize = u64::from(c.u32());
                let begin = if version == 2 {
                    c.u64()
                } else {
                    u64::from(c.u32())
                };
                Var {
                    name,
                    dims,
                    attrs,
                    nc_type,
                    vsize,
                    begin,
                }
            })
            .collect();
        Ok(NcFile {
            numrecs,
            dims,
            attrs,
            vars,
            bytes,
        })
    }

    pub fn dim(&self, name: &str) -> Option<u64> {
        self.dims.iter().find(|(n, _)| n == name).map(|(_, l)| *l)
    }

    fn var(&self, name: &str) -> &Var {
        self.vars.iter().find(|v| v.name == name).unwrap()
    }

    fn attr(&self, var: Option<&str>, name: &str) -> Option<Value> {
        let list = match var {
            None => &self.attrs,
            Some(v) => &self.var(v).attrs,
        };
        list.iter().find(|(n, _)| n == name).map(|(_, v)| v.clone())
    }

    pub fn text_attr(&self, var: Option<&str>, name: &str) -> Option<String> {
        match self.attr(var, name)? {
            Value::Text(s) => Some(s),
            _ => None,
        }
    }

    pub fn int_attr(&self, var: Option<&str>, name: &str) -> Option<Vec<i32>> {
        match self.attr(var, name)? {
            Value::Ints(v) => Some(v),
            _ => None,
        }
    }

    pub fn double_attr(&self, var: Option<&str>, name: &str) -> Option<Vec<f64>> {
        match self.attr(var, name)? {
            Value::Doubles(v) => Some(v),
            _ => None,
        }
    }

    fn record_size(&self) -> u64 {
        let rec: Vec<&Var> = self
            .vars
            .iter()
            .filter(|v| v.dims.first().is_some_and(|&d| self.dims[d].1 == 0))
            .collect();
        rec.iter().map(|v| v.vsize).sum()
    }

    /// The raw bytes of `name` (one record of a record variable).
    fn raw(&self, name: &str, record: Option<u32>) -> &[u8] {
        let v = self.var(name);
        let is_record = v.dims.first().is_some_and(|&d| self.dims[d].1 == 0);
        let n: u64 = v
            .dims
            .iter()
            .filter(|&&d| self.dims[d].1 != 0)
            .map(|&d| self.dims[d].1)
            .product();
        let size = [0, 1, 1, 2, 4, 4, 8][v.nc_type as usize];
        let start = if is_record {
            v.begin + u64::from(record.expect("a record index")) * self.record_size()
        } else {
            v.begin
        };
        &self.bytes[start as usize..(start + n * size) as usize]
    }

    pub fn doubles(&self, name: &str, record: Option<u32>) -> Vec<f64> {
        assert_eq!(self.var(name).nc_type, 6, "{name} is not double");
        self.raw(name, record)
            .chunks(8)
            .map(|c| f64::from_be_bytes(c.try_into().unwrap()))
            .collect()
    }

    pub fn bytes(&self, name: &str, record: Option<u32>) -> Vec<u8> {
        assert_eq!(self.var(name).nc_type, 1, "{name} is not a byte variable");
        self.raw(name, record).to_vec()
    }
}
