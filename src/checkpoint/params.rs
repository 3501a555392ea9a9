//! The parameter file: every scalar of the state and every field of [`StandardParams`] as
//! `key = value` lines, written and read by one visitor per parameter struct.

use super::*;

/// The parameter file's text for `state` and `params`.
pub(super) fn params_text(state: &State, params: &StandardParams) -> Result<String, Error> {
    let g = state.grid();
    let b = |k: BoundaryKind| boundary_name(k).to_string();
    let mut lines = vec![
        ("format".to_string(), FORMAT_NAME.to_string()),
        ("version".into(), FORMAT_VERSION.to_string()),
        ("grid.nx".into(), g.nx().to_string()),
        ("grid.ny".into(), g.ny().to_string()),
        ("grid.dx".into(), format!("{:?}", g.dx())),
        ("grid.dy".into(), format!("{:?}", g.dy())),
        ("grid.x_boundary".into(), b(g.x_boundary())),
        ("grid.y_boundary".into(), b(g.y_boundary())),
        ("state.time".into(), format!("{:?}", state.time)),
        ("state.steps".into(), state.steps.to_string()),
        (
            "state.wind.u_star".into(),
            format!("{:?}", state.wind.u_star),
        ),
        (
            "state.wind.direction".into(),
            format!("{:?}", state.wind.direction),
        ),
        (
            "state.dt_next".into(),
            state.dt_next.map_or("none".into(), |dt| format!("{dt:?}")),
        ),
    ];
    lines.extend(params_lines(params)?);
    for (name, a) in state.f64_fields() {
        lines.push((format!("checksum.{name}"), format!("{:016x}", a.sum())));
    }
    lines.push((
        "checksum.bubble".into(),
        format!("{:016x}", state.bubble.sum()),
    ));
    lines.push((
        "checksum.inflow".into(),
        format!("{:016x}", state.inflow.sum()),
    ));
    let mut text = String::from(
        "# dunefield checkpoint: grid, model time and step count, the standard model's\n\
         # parameters, and a checksum (FNV-1a 64) of each array and, last, of this text.\n\
         # `key = value`, one a line; numbers in Rust's shortest round-trip form.\n",
    );
    for (k, v) in lines {
        text.push_str(&format!("{k} = {v}\n"));
    }
    let sum = text_checksum(&text);
    text.push_str(&format!("{TEXT_CHECKSUM} = {sum:016x}\n"));
    Ok(text)
}

/// The key of the last line of the parameter file: the checksum of every byte before it.
pub(super) const TEXT_CHECKSUM: &str = "checksum.text";

/// FNV-1a (64 bit) over the bytes of `text`.
pub(super) fn text_checksum(text: &str) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        hash ^= u64::from(b);
        hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
    hash
}

/// Checks the parameter file's own checksum (its last line, [`TEXT_CHECKSUM`]) against the
/// bytes before it, whose value `stored` was read.
pub(super) fn verify_text(text: &str, stored: &str, path: &Path) -> Result<(), Error> {
    let key = format!("\n{TEXT_CHECKSUM} =");
    let Some(at) = text.rfind(&key) else {
        return Err(fail(path, format!("no {TEXT_CHECKSUM} line")));
    };
    let body = &text[..at + 1];
    let tail = &text[at + 1..];
    if tail.trim_end().lines().count() != 1 {
        return Err(fail(path, format!("{TEXT_CHECKSUM} is not the last line")));
    }
    let stored = u64::from_str_radix(stored, 16)
        .map_err(|e| fail(path, format!("{TEXT_CHECKSUM} = {stored:?}: {e}")))?;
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

/// Every parameter as `(key, value)`, in file order.
pub(super) fn params_lines(params: &StandardParams) -> Result<Vec<(String, String)>, Error> {
    let mut w = Writer(Vec::new());
    visit_params(&mut w, &mut params.clone())?;
    Ok(w.0)
}

pub(super) fn boundary_name(k: BoundaryKind) -> &'static str {
    match k {
        BoundaryKind::Periodic => "periodic",
        BoundaryKind::Open => "open",
    }
}

pub(super) fn read_grid(e: &mut Entries) -> Result<Grid, Error> {
    let nx = e.parse("grid.nx")?;
    let ny = e.parse("grid.ny")?;
    let dx = e.parse("grid.dx")?;
    let dy = e.parse("grid.dy")?;
    let mut boundary = |key: &str| -> Result<BoundaryKind, Error> {
        match e.take(key)?.as_str() {
            "periodic" => Ok(BoundaryKind::Periodic),
            "open" => Ok(BoundaryKind::Open),
            other => Err(e.bad(key, other, "periodic or open")),
        }
    };
    let x = boundary("grid.x_boundary")?;
    let y = boundary("grid.y_boundary")?;
    Grid::new(nx, ny, dx, dy, x, y).map_err(|err| fail(&e.path, format!("grid: {err}")))
}

/// A walk over every parameter, shared by the writer and the reader so that the two cannot
/// disagree on a key. Each method writes the value under `key` (writer) or replaces it by the
/// file's (reader).
pub(super) trait Visit {
    fn f64(&mut self, key: &str, v: &mut f64) -> Result<(), Error>;
    fn usize(&mut self, key: &str, v: &mut usize) -> Result<(), Error>;
    fn bool(&mut self, key: &str, v: &mut bool) -> Result<(), Error>;
    /// One of `options`: the tag of an enum.
    fn tag(
        &mut self,
        key: &str,
        v: &mut &'static str,
        options: &[&'static str],
    ) -> Result<(), Error>;
    /// `none` or a number.
    fn opt_f64(&mut self, key: &str, v: &mut Option<f64>) -> Result<(), Error>;
}

/// Every field of `p`, destructured exhaustively so that a field added to any of these structs
/// fails to compile here until it is given a key.
pub(super) fn visit_params(v: &mut impl Visit, p: &mut StandardParams) -> Result<(), Error> {
    let StandardParams {
        u_star,
        separation,
        shear,
        saltation,
        avalanche,
        stage_tolerance,
        rho_sand,
        scheme,
        policy,
        influx,
        filter_fraction,
        allow_unstable,
        control,
    } = p;
    v.f64("u_star", u_star)?;
    visit_separation(v, separation)?;
    visit_shear(v, shear)?;
    visit_saltation(v, saltation)?;
    visit_avalanche(v, avalanche)?;
    v.f64("stage_tolerance", stage_tolerance)?;
    v.f64("rho_sand", rho_sand)?;
    let mut tag = match scheme {
        Scheme::ForwardEuler => "forward_euler",
        Scheme::Heun => "heun",
        Scheme::SspRk3 => "ssp_rk3",
        Scheme::Rk4 => "rk4",
    };
    v.tag(
        "scheme",
        &mut tag,
        &["forward_euler", "heun", "ssp_rk3", "rk4"],
    )?;
    *scheme = match tag {
        "forward_euler" => Scheme::ForwardEuler,
        "heun" => Scheme::Heun,
        "rk4" => Scheme::Rk4,
        _ => Scheme::SspRk3,
    };
    visit_policy(v, policy)?;
    v.f64("influx", influx)?;
    v.opt_f64("filter_fraction", filter_fraction)?;
    v.bool("allow_unstable", allow_unstable)?;
    let mut tag = if control.is_some() {
        "spectral"
    } else {
        "none"
    };
    v.tag("control", &mut tag, &["none", "spectral"])?;
    if tag == "none" {
        *control = None;
        return Ok(());
    }
    let StepControl {
        tolerance,
        max_growth,
    } = control.get_or_insert_with(StepControl::default);
    v.f64("control.tolerance", tolerance)?;
    v.f64("control.max_growth", max_growth)
}

pub(super) fn visit_separation(v: &mut impl Visit, p: &mut SeparationParams) -> Result<(), Error> {
    let SeparationParams {
        brink_angle_deg,
        slope_limit_deg,
        filter,
        strict,
    } = p;
    v.f64("separation.brink_angle_deg", brink_angle_deg)?;
    v.f64("separation.slope_limit_deg", slope_limit_deg)?;
    let mut tag = match filter {
        BrinkFilter::Off => "off",
        BrinkFilter::Gaussian { .. } => "gaussian",
    };
    v.tag("separation.filter", &mut tag, &["off", "gaussian"])?;
    match (tag, &mut *filter) {
        ("off", _) => *filter = BrinkFilter::Off,
        (_, BrinkFilter::Gaussian { sigma }) => v.f64("separation.filter.sigma", sigma)?,
        _ => {
            let mut sigma = 0.0;
            v.f64("separation.filter.sigma", &mut sigma)?;
            *filter = BrinkFilter::Gaussian { sigma };
        }
    }
    v.bool("separation.strict", strict)
}

pub(super) fn visit_shear(v: &mut impl Visit, p: &mut ShearParams) -> Result<(), Error> {
    let ShearParams {
        z0,
        l_char,
        kappa,
        rho_air,
        filter,
        padding,
    } = p;
    v.f64("shear.z0", z0)?;
    v.f64("shear.l_char", l_char)?;
    v.f64("shear.kappa", kappa)?;
    v.f64("shear.rho_air", rho_air)?;
    // The filter's numbers, as (key suffix, value) in a fixed order per variant.
    let (mut tag, mut a, mut b) = match *filter {
        Filter::Off => ("off", 0.0, 0.0),
        Filter::Exponential { order, strength } => ("exponential", order, strength),
        Filter::Cutoff { wavelength, order } => ("cutoff", wavelength, order),
    };
    v.tag("shear.filter", &mut tag, &["off", "exponential", "cutoff"])?;
    *filter = match tag {
        "off" => Filter::Off,
        "exponential" => {
            v.f64("shear.filter.order", &mut a)?;
            v.f64("shear.filter.strength", &mut b)?;
            Filter::Exponential {
                order: a,
                strength: b,
            }
        }
        _ => {
            v.f64("shear.filter.wavelength", &mut a)?;
            v.f64("shear.filter.order", &mut b)?;
            Filter::Cutoff {
                wavelength: a,
                order: b,
            }
        }
    };
    v.f64("shear.padding", padding)
}

pub(super) fn visit_saltation(v: &mut impl Visit, p: &mut SaltationParams) -> Result<(), Error> {
    let SaltationParams {
        g,
        kappa,
        rho_air,
        rho_quartz,
        z_m,
        z_1,
        z0,
        d,
        c_d,
        u_star_t,
        gamma,
        alpha,
        entrainment_floor,
        periodic_tolerance,
        max_iterations,
    } = p;
    for (key, x) in [
        ("saltation.g", g),
        ("saltation.kappa", kappa),
        ("saltation.rho_air", rho_air),
        ("saltation.rho_quartz", rho_quartz),
        ("saltation.z_m", z_m),
        ("saltation.z_1", z_1),
        ("saltation.z0", z0),
        ("saltation.d", d),
        ("saltation.c_d", c_d),
        ("saltation.u_star_t", u_star_t),
        ("saltation.gamma", gamma),
        ("saltation.alpha", alpha),
        ("saltation.entrainment_floor", entrainment_floor),
        ("saltation.periodic_tolerance", periodic_tolerance),
    ] {
        v.f64(key, x)?;
    }
    v.usize("saltation.max_iterations", max_iterations)
}

pub(super) fn visit_avalanche(v: &mut impl Visit, p: &mut AvalancheParams) -> Result<(), Error> {
    let AvalancheParams {
        repose_angle_deg,
        relaxed_angle_deg,
        tolerance,
        max_iterations,
    } = p;
    v.f64("avalanche.repose_angle_deg", repose_angle_deg)?;
    v.f64("avalanche.relaxed_angle_deg", relaxed_angle_deg)?;
    v.f64("avalanche.tolerance", tolerance)?;
    v.usize("avalanche.max_iterations", max_iterations)
}

pub(super) fn visit_policy(v: &mut impl Visit, p: &mut StepPolicy) -> Result<(), Error> {
    let StepPolicy {
        max_dt,
        tolerance,
        band,
        safety,
        growth_from,
        deposit_limit,
    } = p;
    v.f64("policy.max_dt", max_dt)?;
    v.f64("policy.tolerance", tolerance)?;
    v.f64("policy.band.0", &mut band.0)?;
    v.f64("policy.band.1", &mut band.1)?;
    v.f64("policy.safety", safety)?;
    v.f64("policy.growth_from", growth_from)?;
    v.opt_f64("policy.deposit_limit", deposit_limit)
}

/// Records every parameter as text.
pub(super) struct Writer(pub(super) Vec<(String, String)>);

impl Visit for Writer {
    fn f64(&mut self, key: &str, v: &mut f64) -> Result<(), Error> {
        if !v.is_finite() {
            return Err(Error::Checkpoint {
                path: PARAMS_FILE.into(),
                reason: format!("parameter {key} = {v} is not finite and cannot be stored"),
            });
        }
        self.0.push((key.into(), format!("{v:?}")));
        Ok(())
    }
    fn usize(&mut self, key: &str, v: &mut usize) -> Result<(), Error> {
        self.0.push((key.into(), v.to_string()));
        Ok(())
    }
    fn bool(&mut self, key: &str, v: &mut bool) -> Result<(), Error> {
        self.0.push((key.into(), v.to_string()));
        Ok(())
    }
    fn tag(&mut self, key: &str, v: &mut &'static str, _: &[&'static str]) -> Result<(), Error> {
        self.0.push((key.into(), (*v).into()));
        Ok(())
    }
    fn opt_f64(&mut self, key: &str, v: &mut Option<f64>) -> Result<(), Error> {
        match v {
            None => {
                self.0.push((key.into(), "none".into()));
                Ok(())
            }
            Some(x) => self.f64(key, x),
        }
    }
}

/// Replaces every parameter by the file's value.
pub(super) struct Reader<'a>(pub(super) &'a mut Entries);

impl Visit for Reader<'_> {
    fn f64(&mut self, key: &str, v: &mut f64) -> Result<(), Error> {
        *v = self.0.parse(key)?;
        if !v.is_finite() {
            return Err(self.0.bad(key, &v.to_string(), "a finite number"));
        }
        Ok(())
    }
    fn usize(&mut self, key: &str, v: &mut usize) -> Result<(), Error> {
        *v = self.0.parse(key)?;
        Ok(())
    }
    fn bool(&mut self, key: &str, v: &mut bool) -> Result<(), Error> {
        *v = self.0.parse(key)?;
        Ok(())
    }
    fn tag(
        &mut self,
        key: &str,
        v: &mut &'static str,
        options: &[&'static str],
    ) -> Result<(), Error> {
        let found = self.0.take(key)?;
        *v = options
            .iter()
            .copied()
            .find(|o| *o == found)
            .ok_or_else(|| self.0.bad(key, &found, &options.join(" or ")))?;
        Ok(())
    }
    fn opt_f64(&mut self, key: &str, v: &mut Option<f64>) -> Result<(), Error> {
        if self.0.map.get(key).is_some_and(|(_, s)| s == "none") {
            self.0.take(key)?;
            *v = None;
        } else {
            let mut x = 0.0;
            self.f64(key, &mut x)?;
            *v = Some(x);
        }
        Ok(())
    }
}

/// The parsed `key = value` lines of a parameter file, consumed key by key.
pub(super) struct Entries {
    path: PathBuf,
    map: BTreeMap<String, (usize, String)>,
}

impl Entries {
    pub(super) fn new(text: &str, path: &Path) -> Result<Self, Error> {
        let mut map = BTreeMap::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let Some((k, v)) = line.split_once('=') else {
                return Err(fail(
                    path,
                    format!("line {}: {line:?} is not `key = value`", n + 1),
                ));
            };
            let k = k.trim().to_string();
            if map
                .insert(k.clone(), (n + 1, v.trim().to_string()))
                .is_some()
            {
                return Err(fail(path, format!("line {}: key {k} appears twice", n + 1)));
            }
        }
        Ok(Entries {
            path: path.to_path_buf(),
            map,
        })
    }

    pub(super) fn take(&mut self, key: &str) -> Result<String, Error> {
        self.map.remove(key).map(|(_, v)| v).ok_or_else(|| {
            fail(
                &self.path,
                format!("key {key} is missing (a truncated or hand-edited file?)"),
            )
        })
    }

    pub(super) fn parse<T: std::str::FromStr>(&mut self, key: &str) -> Result<T, Error>
    where
        T::Err: std::fmt::Display,
    {
        let v = self.take(key)?;
        v.parse()
            .map_err(|e: T::Err| fail(&self.path, format!("{key} = {v:?}: {e}")))
    }

    pub(super) fn bad(&self, key: &str, value: &str, expected: &str) -> Error {
        fail(
            &self.path,
            format!("{key} = {value:?}, expected {expected}"),
        )
    }

    /// Fails on a key no reader took (a newer format or a typo).
    pub(super) fn finish(self) -> Result<(), Error> {
        match self.map.into_iter().next() {
            None => Ok(()),
            Some((k, (line, _))) => Err(fail(&self.path, format!("line {line}: unknown key {k}"))),
        }
    }
}
