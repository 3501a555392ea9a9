//! Least-squares fit of Bagnold's law `v = Φ / (h + C)` to dune velocities and heights.

/// Least-squares fit of Bagnold's law `v = Φ / (h + C)` (see [`bagnold_fit`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BagnoldFit {
    /// Φ, in the units of `v` times those of `h` (m²/yr for `v` in m/yr and `h` in m).
    pub phi: f64,
    /// C, in the units of `h`.
    pub c: f64,
    /// Coefficient of determination of the fit in `v`, `1 − Σ (v − v̂)² / Σ (v − v̄)²`.
    pub r2: f64,
}

/// Fits `v = Φ / (h + C)` to the points `(h, v)` by least squares **in `v`**.
///
/// For a given `C` the best `Φ` is linear, `Φ(C) = Σ v g / Σ g²` with `g = 1 / (h + C)`, so the
/// fit minimises the residual `S(C)` over the one parameter `C > −min h` (every `h + C` positive):
/// a scan of 400 points over `(−min h, 10 max h + 10]` (denser near the pole), refined by golden
/// section in the bracket of the best point. Fitting in `v` rather than the linear fit of `1/v`
/// against `h` keeps a slow outlier (a crest that barely moved between two snapshots has a huge
/// `1/v`) from dominating the fit.
///
/// `None` with fewer than three finite points with `h > 0` and `v > 0`, or when the heights do
/// not vary.
///
/// ```
/// use dunefield::analysis::bagnold_fit;
///
/// let pts: Vec<(f64, f64)> = (1..=25).map(|h| (h as f64, 454.5 / (h as f64 + 0.45))).collect();
/// let fit = bagnold_fit(&pts).unwrap();
/// assert!((fit.phi - 454.5).abs() < 1e-3 && (fit.c - 0.45).abs() < 1e-5);
/// ```
pub fn bagnold_fit(points: &[(f64, f64)]) -> Option<BagnoldFit> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|&(h, v)| h.is_finite() && v.is_finite() && h > 0.0 && v > 0.0)
        .collect();
    if pts.len() < 3 {
        return None;
    }
    let h_min = pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let h_max = pts.iter().map(|p| p.0).fold(0.0, f64::max);
    if h_max - h_min <= 1e-12 * h_max {
        return None;
    }
    // Φ(C) and the residual S(C).
    let phi_of = |c: f64| {
        let (vg, gg) = pts.iter().fold((0.0, 0.0), |(vg, gg), &(h, v)| {
            let g = 1.0 / (h + c);
            (vg + v * g, gg + g * g)
        });
        vg / gg
    };
    let residual = |c: f64| {
        let phi = phi_of(c);
        pts.iter()
            .map(|&(h, v)| (v - phi / (h + c)).powi(2))
            .sum::<f64>()
    };
    // C = −h_min + span · s², s in (0, 1]: dense near the pole, where S changes fastest.
    let span = h_min + 10.0 * h_max + 10.0;
    let c_of = |s: f64| -h_min + span * s * s;
    const SCAN: usize = 400;
    let best = (1..=SCAN)
        .map(|k| (k, residual(c_of(k as f64 / SCAN as f64))))
        .filter(|(_, r)| r.is_finite())
        .min_by(|a, b| a.1.total_cmp(&b.1))?
        .0;
    let (mut lo, mut hi) = (
        (best - 1) as f64 / SCAN as f64,
        ((best + 1).min(SCAN)) as f64 / SCAN as f64,
    );
    let gold = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (hi - gold * (hi - lo), lo + gold * (hi - lo));
    let (mut ra, mut rb) = (residual(c_of(a)), residual(c_of(b)));
    for _ in 0..100 {
        if ra <= rb {
            hi = b;
            (b, rb) = (a, ra);
            a = hi - gold * (hi - lo);
            ra = residual(c_of(a));
        } else {
            lo = a;
            (a, ra) = (b, rb);
            b = lo + gold * (hi - lo);
            rb = residual(c_of(b));
        }
    }
    let c = c_of(0.5 * (lo + hi));
    let phi = phi_of(c);
    let mean = pts.iter().map(|p| p.1).sum::<f64>() / pts.len() as f64;
    let total: f64 = pts.iter().map(|p| (p.1 - mean).powi(2)).sum();
    let r2 = if total > 0.0 {
        1.0 - residual(c) / total
    } else {
        1.0
    };
    (phi.is_finite() && c.is_finite()).then_some(BagnoldFit { phi, c, r2 })
}
