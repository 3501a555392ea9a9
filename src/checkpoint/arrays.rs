//! The state's arrays: `.npy` files with a checksum each.

use super::*;

/// FNV-1a (64 bit) over the little-endian bytes of each word: a checksum that detects a
/// damaged or edited array.
pub(super) fn checksum(words: impl IntoIterator<Item = u64>) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for w in words {
        for b in w.to_le_bytes() {
            hash ^= u64::from(b);
            hash = hash.wrapping_mul(0x0100_0000_01b3);
        }
    }
    hash
}

/// An array type the checkpoint stores: its checksum and shape.
pub(super) trait Stored: ReadNpyExt + Sized {
    type Shape: PartialEq + std::fmt::Debug;
    fn sum(&self) -> u64;
    fn shape_of(&self) -> Self::Shape;
}

impl Stored for Array2<f64> {
    type Shape = (usize, usize);
    fn sum(&self) -> u64 {
        checksum(self.iter().map(|v| v.to_bits()))
    }
    fn shape_of(&self) -> (usize, usize) {
        self.dim()
    }
}

impl Stored for Array2<bool> {
    type Shape = (usize, usize);
    fn sum(&self) -> u64 {
        checksum(self.iter().map(|&v| u64::from(v)))
    }
    fn shape_of(&self) -> (usize, usize) {
        self.dim()
    }
}

impl Stored for Array1<f64> {
    type Shape = usize;
    fn sum(&self) -> u64 {
        checksum(self.iter().map(|v| v.to_bits()))
    }
    fn shape_of(&self) -> usize {
        self.len()
    }
}

pub(super) fn read_array<A: Stored>(
    dir: &Path,
    name: &str,
    shape: A::Shape,
    sum: u64,
) -> Result<A, Error> {
    let path = dir.join(format!("{name}.npy"));
    let file = File::open(&path).map_err(|e| io(&path, e))?;
    let a = A::read_npy(std::io::BufReader::new(file)).map_err(|e| fail(&path, e.to_string()))?;
    if a.shape_of() != shape {
        return Err(fail(
            &path,
            format!("shape {:?}, the grid needs {shape:?}", a.shape_of()),
        ));
    }
    let found = a.sum();
    if found != sum {
        return Err(fail(
            &path,
            format!(
                "checksum {found:016x} differs from {sum:016x} in {PARAMS_FILE}: the file was \
                 damaged or changed"
            ),
        ));
    }
    Ok(a)
}
