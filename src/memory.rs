//! Memory: grid-sized buffers allocated fallibly, and the memory a run may use.
//!
//! Every buffer whose length grows with the number of cells is allocated here, with
//! [`Vec::try_reserve_exact`], so that a grid too large for the machine is an
//! [`Error::OutOfMemory`] naming the buffer instead of an aborted process. Filled buffers are
//! written once when they are made, so the memory they take is resident from the start and
//! the peak of a run is reached at its construction, not somewhere in its middle.

use ndarray::Array2;

use crate::Error;

/// Bytes of `n` values of `T`, saturating.
pub(crate) fn bytes_of<T>(n: usize) -> u128 {
    (n as u128).saturating_mul(std::mem::size_of::<T>() as u128)
}

/// An empty vector with room for `n` values, or [`Error::OutOfMemory`] naming `what`.
pub(crate) fn with_capacity<T>(what: &'static str, n: usize) -> Result<Vec<T>, Error> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| Error::OutOfMemory {
        what,
        bytes: bytes_of::<T>(n),
    })?;
    Ok(v)
}

/// A vector of `n` copies of `value`, or [`Error::OutOfMemory`] naming `what`.
pub(crate) fn filled<T: Clone>(what: &'static str, n: usize, value: T) -> Result<Vec<T>, Error> {
    let mut v = with_capacity(what, n)?;
    v.resize(n, value);
    Ok(v)
}

/// A row-major array of `shape` filled with `value`, or [`Error::OutOfMemory`] naming `what`.
pub(crate) fn array<T: Clone>(
    what: &'static str,
    shape: (usize, usize),
    value: T,
) -> Result<Array2<T>, Error> {
    let too_large = || Error::OutOfMemory {
        what,
        bytes: (shape.0 as u128)
            .saturating_mul(shape.1 as u128)
            .saturating_mul(std::mem::size_of::<T>() as u128),
    };
    let n = shape.0.checked_mul(shape.1).ok_or_else(too_large)?;
    Array2::from_shape_vec(shape, filled(what, n, value)?).map_err(|_| too_large())
}

/// A row-major copy of `a`, or [`Error::OutOfMemory`] naming `what`.
pub(crate) fn copy<T: Clone>(what: &'static str, a: &Array2<T>) -> Result<Array2<T>, Error> {
    let mut v = with_capacity(what, a.len())?;
    v.extend(a.iter().cloned());
    Array2::from_shape_vec(a.dim(), v).map_err(|_| Error::OutOfMemory {
        what,
        bytes: bytes_of::<T>(a.len()),
    })
}

/// The memory a run may use, in bytes: the least of the machine's physical memory, the
/// memory limit of the process's control group and the address space left under its limit
/// (on Linux, where these can be read; elsewhere the address space, `isize::MAX` bytes).
pub(crate) fn limit() -> u128 {
    let mut limit = isize::MAX as u128;
    for bound in [physical(), control_group(), address_space_left()]
        .into_iter()
        .flatten()
    {
        limit = limit.min(bound);
    }
    limit
}

/// `MemTotal` of `/proc/meminfo`.
fn physical() -> Option<u128> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    kib_field(&text, "MemTotal:")
}

/// The cgroup (v2) memory limit, `None` where there is none.
fn control_group() -> Option<u128> {
    let text = std::fs::read_to_string("/sys/fs/cgroup/memory.max").ok()?;
    text.trim().parse().ok()
}

/// The soft address-space limit (`ulimit -v`) less the address space already mapped.
fn address_space_left() -> Option<u128> {
    let limits = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = limits
        .lines()
        .find(|l| l.starts_with("Max address space"))?;
    let soft: u128 = line.split_whitespace().nth(3)?.parse().ok()?;
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let mapped = kib_field(&status, "VmSize:").unwrap_or(0);
    Some(soft.saturating_sub(mapped))
}

/// The value of a `Name:   123 kB` line, in bytes.
fn kib_field(text: &str, name: &str) -> Option<u128> {
    let line = text.lines().find(|l| l.starts_with(name))?;
    let kib: u128 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_impossible_buffer_is_an_error_naming_it() {
        let err = filled("test buffer", usize::MAX / 8, 0.0f64).unwrap_err();
        assert_eq!(
            err,
            Error::OutOfMemory {
                what: "test buffer",
                bytes: (usize::MAX / 8) as u128 * 8
            }
        );
        let err = array("test array", (usize::MAX, 2), 0u8).unwrap_err();
        assert!(
            matches!(
                err,
                Error::OutOfMemory {
                    what: "test array",
                    ..
                }
            ),
            "{err}"
        );
        let err = with_capacity::<[f64; 4]>("lists", usize::MAX / 4).unwrap_err();
        assert!(
            matches!(err, Error::OutOfMemory { what: "lists", .. }),
            "{err}"
        );
    }

    #[test]
    fn buffers_have_the_length_and_value_asked_for() {
        let a = array("a", (3, 4), 2.5).unwrap();
        assert_eq!(a.dim(), (3, 4));
        assert!(a.iter().all(|&v| v == 2.5));
        assert!(a.is_standard_layout());
        let c = copy("c", &a.t().to_owned()).unwrap();
        assert_eq!(c, a.t());
        assert!(c.is_standard_layout());
        assert_eq!(with_capacity::<u8>("v", 10).unwrap().capacity(), 10);
    }

    #[test]
    fn the_limit_reads_the_machine() {
        let limit = limit();
        assert!(limit > 1 << 20 && limit <= isize::MAX as u128, "{limit}");
        assert_eq!(
            kib_field("VmSize:\t  1234 kB\n", "VmSize:"),
            Some(1234 * 1024)
        );
    }
}
