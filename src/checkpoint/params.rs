//! The parameter file: the grid, the state's scalars, every field of [`StandardParams`] (its
//! serde representation, as in a case file's `[model]`), the arrays' checksums and, last, the
//! file's own checksum, as TOML.

use serde::{Deserialize, Serialize};

use super::*;
use crate::state::GridSpec;

/// The state's scalars.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct StateEntry {
    time: f64,
    steps: u64,
    #[serde(with = "crate::off")]
    dt_next: Option<f64>,
    wind: Wind,
}

/// The whole file but its last line.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    format: String,
    version: u32,
    grid: GridSpec,
    state: StateEntry,
    model: StandardParams,
    /// The arrays' checksums (16 hex digits each) and, on reading, the file's own (`text`).
    checksum: BTreeMap<String, String>,
}

/// What the parameter file holds.
pub(super) struct Parsed {
    pub(super) grid: Grid,
    pub(super) time: f64,
    pub(super) steps: u64,
    pub(super) dt_next: Option<f64>,
    pub(super) wind: Wind,
    pub(super) params: StandardParams,
    pub(super) sums: BTreeMap<String, u64>,
}

/// The key of the last line of the parameter file (in its `[checksum]` table): the checksum of
/// every byte before it.
pub(super) const TEXT_CHECKSUM: &str = "text";

/// The largest integer (a step count, an iteration limit) the file holds: TOML's integers are
/// 64-bit signed.
pub(super) const LARGEST_COUNT: u64 = i64::MAX as u64;

/// The parameter file's text for `state` and `params`.
pub(super) fn params_text(state: &State, params: &StandardParams) -> Result<String, Error> {
    let g = state.grid();
    let mut checksum = BTreeMap::new();
    for (name, a) in state.f64_fields() {
        checksum.insert(name.to_string(), format!("{:016x}", a.sum()));
    }
    checksum.insert("bubble".into(), format!("{:016x}", state.bubble.sum()));
    checksum.insert("inflow".into(), format!("{:016x}", state.inflow.sum()));
    checksum.insert("inflow_y".into(), format!("{:016x}", state.inflow_y.sum()));
    let file = File {
        format: FORMAT_NAME.into(),
        version: FORMAT_VERSION,
        grid: GridSpec::from(g),
        state: StateEntry {
            time: state.time,
            steps: state.steps,
            dt_next: state.dt_next,
            wind: state.wind,
        },
        model: params.clone(),
        checksum,
    };
    if state.steps > LARGEST_COUNT {
        return Err(fail(
            Path::new(PARAMS_FILE),
            format!(
                "state.steps = {} is above {LARGEST_COUNT}, the largest integer a checkpoint holds",
                state.steps
            ),
        ));
    }
    // The only way serialisation fails: a count (max_iterations) above i64::MAX.
    let value = toml::Value::try_from(&file).map_err(|e| {
        fail(
            Path::new(PARAMS_FILE),
            format!("a parameter cannot be written ({e}): counts must be at most {LARGEST_COUNT}"),
        )
    })?;
    if let Some((key, v)) = flat(&value).into_iter().find(|(_, v)| !finite(v)) {
        return Err(fail(
            Path::new(PARAMS_FILE),
            format!(
                "{key} = {v} is not finite: refusing to write a checkpoint that cannot be read"
            ),
        ));
    }
    let body = toml::to_string(&file)
        .map_err(|e| Error::Internal(format!("the parameter file does not serialise: {e}")))?;
    let mut text = String::from(
        "# dunefield checkpoint: grid, model time and step count, the standard model's\n\
         # parameters, and a checksum (FNV-1a 64) of each array and, last, of this text.\n",
    );
    text.push_str(&body);
    // The last line joins the `[checksum]` table, which must be the file's last.
    let last_table = body.rfind("\n[").map(|i| &body[i + 1..]);
    if !last_table.is_some_and(|t| t.starts_with("[checksum]\n")) {
        return Err(Error::Internal(
            "the [checksum] table is not the parameter file's last".into(),
        ));
    }
    let sum = text_checksum(&text);
    text.push_str(&format!("{TEXT_CHECKSUM} = \"{sum:016x}\"\n"));
    Ok(text)
}

fn finite(v: &toml::Value) -> bool {
    v.as_float().is_none_or(f64::is_finite)
}

/// Reads a version-3 file as the build that wrote it ran: its erosion switched fully on over
/// any sand (`model.saltation.erodible_depth = 0`, a key version 3 did not have). The text
/// checksum still covers the file as written.
fn upgrade_from_3(table: &mut toml::Table) {
    if let Some(toml::Value::Table(model)) = table.get_mut("model") {
        let saltation = model
            .entry("saltation")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(saltation) = saltation {
            saltation
                .entry("erodible_depth")
                .or_insert(toml::Value::Float(0.0));
        }
    }
}

/// Every leaf of `value` under its dotted key, in file order (arrays of numbers as one leaf).
pub(crate) fn flat(value: &toml::Value) -> Vec<(String, toml::Value)> {
    fn walk(prefix: &str, v: &toml::Value, out: &mut Vec<(String, toml::Value)>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&key, v, out);
                }
            }
            toml::Value::Array(a) if a.iter().any(|x| x.is_table()) => {
                for (i, v) in a.iter().enumerate() {
                    walk(&format!("{prefix}[{i}]"), v, out);
                }
            }
            v => out.push((prefix.to_string(), v.clone())),
        }
    }
    let mut out = Vec::new();
    walk("", value, &mut out);
    out
}

/// FNV-1a (64 bit) over the bytes of `text`.
pub(super) fn text_checksum(text: &str) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        hash ^= u64::from(b);
        hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
    hash
}

/// Checks the parameter file's own checksum (its last line) against the bytes before it,
/// whose value `stored` was read.
fn verify_text(text: &str, stored: &str, path: &Path) -> Result<(), Error> {
    let key = format!("\n{TEXT_CHECKSUM} =");
    let Some(at) = text.rfind(&key) else {
        return Err(fail(path, format!("no checksum.{TEXT_CHECKSUM} line")));
    };
    let body = &text[..at + 1];
    let tail = &text[at + 1..];
    if tail.trim_end().lines().count() != 1 {
        return Err(fail(
            path,
            format!("checksum.{TEXT_CHECKSUM} is not the last line"),
        ));
    }
    let stored = u64::from_str_radix(stored, 16)
        .map_err(|e| fail(path, format!("checksum.{TEXT_CHECKSUM} = {stored:?}: {e}")))?;
    let found = text_checksum(body);
    if found != stored {
        return Err(fail(
            path,
            format!(
                "the parameter file's checksum is {found:016x}, it says {stored:016x}: the file was changed or damaged"
            ),
        ));
    }
    Ok(())
}

/// Reads the parameter file's `text` (at `path`): its syntax, format and version, every key
/// (unknown keys refused, every number finite), the grid, the checksums, and last the file's
/// own checksum.
pub(super) fn parse_params(text: &str, path: &Path) -> Result<Parsed, Error> {
    let mut table: toml::Table =
        toml::from_str(text).map_err(|e| fail(path, e.message().to_string()))?;
    // Format and version first, so that another file or version is named as such.
    match table.get("format").and_then(|v| v.as_str()) {
        Some(FORMAT_NAME) => {}
        other => {
            return Err(fail(
                path,
                format!("format = {other:?}, expected {FORMAT_NAME:?}"),
            ));
        }
    }
    match table.get("version").and_then(toml::Value::as_integer) {
        Some(v) if v == i64::from(FORMAT_VERSION) => {}
        Some(3) => upgrade_from_3(&mut table),
        other => {
            let shown = other.map_or_else(|| "missing".into(), |v| v.to_string());
            return Err(fail(
                path,
                format!("format version {shown}; this build reads version {FORMAT_VERSION}"),
            ));
        }
    }
    let value = toml::Value::Table(table);
    if let Some((key, v)) = flat(&value).into_iter().find(|(_, v)| !finite(v)) {
        return Err(fail(path, format!("{key} = {v}: expected a finite number")));
    }
    let file: File = serde_path_to_error::deserialize(value).map_err(|e| {
        let key = e.path().to_string();
        fail(path, format!("{key}: {}", e.into_inner().message()))
    })?;
    let mut checksum = file.checksum;
    let Some(text_sum) = checksum.remove(TEXT_CHECKSUM) else {
        return Err(fail(path, format!("checksum.{TEXT_CHECKSUM} is missing")));
    };
    let mut sums = BTreeMap::new();
    for name in F64_FIELDS.iter().chain(&["bubble", "inflow", "inflow_y"]) {
        let Some(sum) = checksum.remove(*name) else {
            // Written before the lateral inflow existed: read as zero.
            if *name == "inflow_y" {
                continue;
            }
            return Err(fail(path, format!("checksum.{name} is missing")));
        };
        let sum = u64::from_str_radix(&sum, 16)
            .map_err(|e| fail(path, format!("checksum.{name} = {sum:?}: {e}")))?;
        sums.insert(name.to_string(), sum);
    }
    if let Some(extra) = checksum.keys().next() {
        return Err(fail(path, format!("checksum.{extra}: unknown key")));
    }
    let grid = file
        .grid
        .grid()
        .map_err(|e| fail(path, format!("grid: {e}")))?;
    // Last, so that a value that does not parse is named first; a value that parses but was
    // changed (a flipped bit in a digit) is caught here.
    verify_text(text, &text_sum, path)?;
    Ok(Parsed {
        grid,
        time: file.state.time,
        steps: file.state.steps,
        dt_next: file.state.dt_next,
        wind: file.state.wind,
        params: file.model,
        sums,
    })
}

/// Every parameter of `params` as `(dotted key, value)`, in file order.
pub(super) fn params_lines(params: &StandardParams) -> Result<Vec<(String, String)>, Error> {
    let value = toml::Value::try_from(params)
        .map_err(|e| Error::Internal(format!("the parameters do not serialise: {e}")))?;
    Ok(flat(&value)
        .into_iter()
        .map(|(k, v)| (k, v.to_string()))
        .collect())
}
