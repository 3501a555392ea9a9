//! Dune analysis on synthetic profiles whose answers are known in closed form: trains of
//! triangular dunes (windward 10°, lee 34°) on a flat bed, sharp or with a parabolic crest cap
//! tangent to both flanks, sampled at cell centres `x = (i + ½) dx`.

use dunefield::Error;
use dunefield::analysis::{
    CrestFit, DuneParams, TrackParams, analyse, bedforms_in_slice, dunes_in_slice, migration,
    profile_shift, spacings, track,
};
use dunefield::surface::{BoundaryKind, Grid};
use ndarray::{Array1, Array2};
use proptest::prelude::*;

fn tan(deg: f64) -> f64 {
    deg.to_radians().tan()
}

/// A triangular dune with apex (`xa`, `a`) over a flat bed at 0, windward 10°, lee 34°; with
/// `c > 0` its crest is the parabola `a − c (x − xa)²` between the points where that parabola's
/// slope equals the flanks' (so the surface is C¹ and the crest apex is still (`xa`, `a`)).
#[derive(Clone, Copy, Debug)]
struct Tri {
    xa: f64,
    a: f64,
    c: f64,
}

const UP: f64 = 10.0;
const LEE: f64 = 34.0;

impl Tri {
    fn sharp(xa: f64, a: f64) -> Self {
        Tri { xa, a, c: 0.0 }
    }
    fn round(xa: f64, a: f64) -> Self {
        Tri { xa, a, c: 0.05 }
    }
    fn h(&self, x: f64) -> f64 {
        let (s1, s2) = (tan(UP), tan(LEE));
        let v = if self.c == 0.0 {
            if x < self.xa {
                self.a - s1 * (self.xa - x)
            } else {
                self.a - s2 * (x - self.xa)
            }
        } else {
            let (x1, x2) = (self.xa - s1 / (2.0 * self.c), self.xa + s2 / (2.0 * self.c));
            if x < x1 {
                self.a - s1 * s1 / (4.0 * self.c) - s1 * (x1 - x)
            } else if x > x2 {
                self.a - s2 * s2 / (4.0 * self.c) - s2 * (x - x2)
            } else {
                self.a - self.c * (x - self.xa).powi(2)
            }
        };
        v.max(0.0)
    }
    /// Where the lee slope reaches `deg` (on the cap of a rounded dune; the apex of a sharp one).
    fn brink(&self, deg: f64) -> (f64, f64) {
        if self.c == 0.0 {
            (self.xa, self.a)
        } else {
            let d = tan(deg) / (2.0 * self.c);
            (self.xa + d, self.a - self.c * d * d)
        }
    }
    /// The foot of the lee slope on the bed.
    fn foot(&self) -> f64 {
        let s2 = tan(LEE);
        if self.c == 0.0 {
            self.xa + self.a / s2
        } else {
            let x2 = self.xa + s2 / (2.0 * self.c);
            x2 + (self.a - s2 * s2 / (4.0 * self.c)) / s2
        }
    }
    /// The toe of the windward slope on the bed.
    fn toe(&self) -> f64 {
        let s1 = tan(UP);
        if self.c == 0.0 {
            self.xa - self.a / s1
        } else {
            let x1 = self.xa - s1 / (2.0 * self.c);
            x1 - (self.a - s1 * s1 / (4.0 * self.c)) / s1
        }
    }
}

/// The train sampled on `n` cells of `dx`; on a periodic slice each dune is evaluated at the
/// nearest of its images.
fn profile(dunes: &[Tri], n: usize, dx: f64, periodic: bool) -> Array1<f64> {
    let l = n as f64 * dx;
    Array1::from_shape_fn(n, |i| {
        let x = (i as f64 + 0.5) * dx;
        dunes
            .iter()
            .map(|d| {
                if periodic {
                    [-l, 0.0, l].iter().map(|s| d.h(x + s)).fold(0.0, f64::max)
                } else {
                    d.h(x)
                }
            })
            .fold(0.0, f64::max)
    })
}

fn p() -> DuneParams {
    DuneParams::default()
}

#[test]
fn rounded_crests_are_located_exactly_by_the_parabola() {
    // On a parabolic cap spanning the three cells around the maximum the vertex of the
    // interpolating parabola is the apex itself, and the face slopes vary linearly, so crest,
    // crest height and brink are exact to round-off; the dunes stand on a flat bed at 0, so
    // the trough is 0 and the height is the apex height.
    let train = [
        Tri::round(60.3, 1.5),
        Tri::round(140.77, 3.0),
        Tri::round(230.15, 2.2),
    ];
    let h = profile(&train, 300, 1.0, false);
    let dunes = dunes_in_slice(h.view(), 1.0, false, &p()).unwrap();
    assert_eq!(dunes.len(), 3);
    for (d, t) in dunes.iter().zip(&train) {
        assert!((d.crest_x - t.xa).abs() < 1e-9, "{} vs {}", d.crest_x, t.xa);
        assert!((d.crest_h - t.a).abs() < 1e-9);
        assert_eq!(d.trough_h, 0.0);
        assert!((d.height - t.a).abs() < 1e-9);
        let s = d.slip_face.expect("a 34° lee has a slip face");
        let (bx, bh) = t.brink(20.0);
        assert!((s.brink_x - bx).abs() < 1e-9, "{} vs {bx}", s.brink_x);
        // The brink height is interpolated linearly between cell centres: on a parabola of
        // curvature 2c that is off by at most c dx² / 4.
        assert!((s.brink_h - bh).abs() <= t.c / 4.0 + 1e-12);
        // The foot is a kink (34° onto a flat bed): located to within one cell.
        assert!(
            (s.foot_x - t.foot()).abs() <= 1.0,
            "{} vs {}",
            s.foot_x,
            t.foot()
        );
        assert!(s.foot_h.abs() <= tan(LEE));
    }
    // Troughs: a cell of the flat bed between the previous foot (the inlet for the first dune)
    // and this dune's toe.
    let feet = [0.0, train[0].foot(), train[1].foot()];
    for ((d, t), f) in dunes.iter().zip(&train).zip(feet) {
        assert!(d.trough_x >= f && d.trough_x <= t.toe(), "{}", d.trough_x);
    }
    let sp = spacings(&dunes, 300.0, false);
    assert_eq!(sp.len(), 2);
    assert!((sp[0] - 80.47).abs() < 1e-9 && (sp[1] - 89.38).abs() < 1e-9);
}

#[test]
fn sharp_triangles_are_located_to_within_a_cell() {
    // A sharp apex is a kink: the highest cell is one of the two cells bracketing it, and the
    // parabola through three cells of a kink has its vertex within those two cells, so the
    // crest is within one cell of the apex, and the crest height is within one cell's drop on
    // the lee slope. The brink of a sharp dune is its apex.
    let train = [
        Tri::sharp(50.4, 2.0),
        Tri::sharp(120.0, 1.0),
        Tri::sharp(190.71, 4.0),
    ];
    for dx in [0.5, 1.0] {
        let n = (250.0 / dx) as usize;
        let h = profile(&train, n, dx, false);
        let dunes = dunes_in_slice(h.view(), dx, false, &p()).unwrap();
        assert_eq!(dunes.len(), 3);
        for (d, t) in dunes.iter().zip(&train) {
            assert!((d.crest_x - t.xa).abs() <= dx, "{} vs {}", d.crest_x, t.xa);
            assert!((d.height - t.a).abs() <= tan(LEE) * dx);
            let s = d.slip_face.unwrap();
            assert!((s.brink_x - t.xa).abs() <= dx);
            assert!((s.foot_x - t.foot()).abs() <= dx);
            assert!((s.drop() - t.a).abs() <= tan(LEE) * dx);
        }
    }
}

#[test]
fn sharp_crests_are_located_exactly_by_the_flank_lines() {
    // The two cells on either side of the top lie on the straight flanks of a sharp triangle,
    // so the lines through them meet at the apex itself, wherever it falls between cell
    // centres: crest, height and so a translation are exact to round-off. (The parabola is
    // biased by up to ~0.6 cells here; see the test above for its cell-accuracy bound.)
    let lines = p().with_crest_fit(CrestFit::Lines);
    for k in 0..40 {
        let xa = 50.0 + 0.025 * k as f64;
        for (dx, periodic) in [(1.0, false), (0.5, true)] {
            let h = profile(&[Tri::sharp(xa, 2.0)], (100.0 / dx) as usize, dx, periodic);
            let d = dunes_in_slice(h.view(), dx, periodic, &lines).unwrap();
            assert_eq!(d.len(), 1);
            assert!((d[0].crest_x - xa).abs() < 1e-9, "{} vs {xa}", d[0].crest_x);
            assert!((d[0].height - 2.0).abs() < 1e-9);
        }
    }
    // Migration by 3.37 m of sharp dunes on an open slice, measured exactly.
    let train = [Tri::sharp(40.0, 2.0), Tri::sharp(100.0, 3.0)];
    let moved = train.map(|t| Tri {
        xa: t.xa + 3.37,
        ..t
    });
    let a = dunes_in_slice(profile(&train, 160, 1.0, false).view(), 1.0, false, &lines).unwrap();
    let b = dunes_in_slice(profile(&moved, 160, 1.0, false).view(), 1.0, false, &lines).unwrap();
    let t = track(
        &a,
        &b,
        10.0,
        160.0,
        false,
        &TrackParams::new(10.0, 0.0).unwrap(),
    )
    .unwrap();
    assert_eq!(t.len(), 2);
    assert!(t.iter().all(|t| (t.velocity - 0.337).abs() < 1e-10));
    // Near an open end the lines are not available and the parabola is used.
    let h = profile(&[Tri::sharp(1.7, 0.3)], 20, 1.0, false);
    let by_lines = dunes_in_slice(h.view(), 1.0, false, &lines).unwrap();
    let by_parabola = dunes_in_slice(h.view(), 1.0, false, &p()).unwrap();
    assert_eq!(by_lines, by_parabola);
    assert_eq!(by_lines.len(), 1);
}

#[test]
fn a_dune_straddling_the_periodic_boundary_is_one_dune() {
    // L = 100 m. Dune A has its apex at 2.3 m, so its windward flank wraps onto the end of the
    // slice; B stands in the middle. Spacings wrap and sum to L.
    let a = Tri::round(2.3, 1.0);
    let b = Tri::round(60.2, 2.5);
    let h = profile(&[a, b], 100, 1.0, true);
    let dunes = dunes_in_slice(h.view(), 1.0, true, &p()).unwrap();
    assert_eq!(dunes.len(), 2);
    assert!((dunes[0].crest_x - 2.3).abs() < 1e-9);
    assert!((dunes[1].crest_x - 60.2).abs() < 1e-9);
    assert!((dunes[0].height - 1.0).abs() < 1e-9 && (dunes[1].height - 2.5).abs() < 1e-9);
    // A's upwind trough is on the flat between B's foot and A's toe (wrapped by −L).
    let tx = dunes[0].trough_x;
    let tx = if tx > 50.0 { tx - 100.0 } else { tx };
    assert!(tx >= b.foot() - 100.0 && tx <= a.toe(), "{tx}");
    let sp = spacings(&dunes, 100.0, true);
    assert_eq!(sp.len(), 2);
    assert!((sp[0] - 57.9).abs() < 1e-9 && (sp[1] - 42.1).abs() < 1e-9);

    // Now a slip face across the boundary: apex at 97.9, brink at 97.9 + 3.64 − 100.
    let c = Tri::round(97.9, 2.0);
    let h = profile(&[c], 100, 1.0, true);
    let dunes = dunes_in_slice(h.view(), 1.0, true, &p()).unwrap();
    assert_eq!(dunes.len(), 1);
    let s = dunes[0].slip_face.unwrap();
    let expected = c.brink(20.0).0 - 100.0;
    assert!(
        expected > 0.0 && (s.brink_x - expected).abs() < 1e-9,
        "{}",
        s.brink_x
    );
    assert!((s.foot_x - (c.foot() - 100.0)).abs() <= 1.0);
    assert!((s.length(100.0) - (c.foot() - c.brink(20.0).0)).abs() <= 1.0);
    assert_eq!(spacings(&dunes, 100.0, true), vec![100.0]);
    // The single dune's upwind trough is found by wrapping all the way round: the flat bed.
    assert_eq!(dunes[0].trough_h, 0.0);
}

#[test]
fn translation_by_a_non_integer_distance_gives_that_velocity() {
    // The same analytic train shifted by 3.37 m in 3.37e4 s migrates at 1e-4 m/s; one dune
    // crosses the periodic boundary while moving. Rounded crests: exact to round-off.
    let shift = 3.37;
    let dt = 3.37e4;
    let train = [
        Tri::round(20.45, 1.2),
        Tri::round(75.0, 2.0),
        Tri::round(117.8, 0.8),
    ];
    let moved: Vec<Tri> = train
        .iter()
        .map(|t| Tri {
            xa: (t.xa + shift) % 120.0,
            ..*t
        })
        .collect();
    let (n, dx, l) = (240, 0.5, 120.0);
    let h0 = profile(&train, n, dx, true);
    let h1 = profile(&moved, n, dx, true);
    let before = dunes_in_slice(h0.view(), dx, true, &p()).unwrap();
    let after = dunes_in_slice(h1.view(), dx, true, &p()).unwrap();
    assert_eq!((before.len(), after.len()), (3, 3));
    let limits = TrackParams::new(10.0, 0.0).unwrap();
    let tracked = track(&before, &after, dt, l, true, &limits).unwrap();
    assert_eq!(tracked.len(), 3);
    for t in &tracked {
        assert!((t.displacement - shift).abs() < 1e-9, "{}", t.displacement);
        assert!((t.velocity - 1e-4).abs() < 1e-9 / dt);
        assert_eq!(t.height, after[t.after].height);
        assert!((t.height - t.height_before).abs() < 1e-9);
    }
    // The dune that crossed the boundary (117.8 → 1.17) is among them.
    assert!(
        tracked
            .iter()
            .any(|t| (before[t.before].crest_x - 117.8).abs() < 1e-9
                && (after[t.after].crest_x - 1.17).abs() < 1e-9)
    );

    // Sharp crests on an open slice: the displacement is measured to within two cells' bias
    // of the kink (each crest within dx), and is not quantised to whole cells.
    let sharp = [Tri::sharp(40.0, 2.0), Tri::sharp(100.0, 3.0)];
    let sharp_moved: Vec<Tri> = sharp
        .iter()
        .map(|t| Tri {
            xa: t.xa + shift,
            ..*t
        })
        .collect();
    let before = dunes_in_slice(profile(&sharp, 160, 1.0, false).view(), 1.0, false, &p()).unwrap();
    let after = dunes_in_slice(
        profile(&sharp_moved, 160, 1.0, false).view(),
        1.0,
        false,
        &p(),
    )
    .unwrap();
    let tracked = track(&before, &after, dt, 160.0, false, &limits).unwrap();
    assert_eq!(tracked.len(), 2);
    for t in &tracked {
        assert!((t.displacement - shift).abs() <= 2.0, "{}", t.displacement);
        assert!(t.displacement.fract() != 0.0);
    }
}

/// A fixed pseudo-random sequence in [−1, 1) (SplitMix64), so noisy profiles are reproducible.
fn noise(seed: u64, n: usize) -> Vec<f64> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        })
        .collect()
}

#[test]
fn noise_below_the_threshold_makes_no_dunes() {
    // Noise of amplitude 0.049 m has a range below 0.1 m, so no maximum can have a prominence
    // of min_height = 0.1 m: however many local maxima there are, none is a dune.
    for periodic in [true, false] {
        let h = Array1::from(noise(7, 500)).mapv(|v| 0.5 + 0.049 * v);
        let dunes = dunes_in_slice(h.view(), 1.0, periodic, &p()).unwrap();
        assert!(dunes.is_empty(), "{dunes:?}");
    }
    // The same noise on a dune train leaves the count and heights (to the noise) unchanged.
    let train = [Tri::sharp(40.0, 1.5), Tri::sharp(110.0, 2.5)];
    let h = profile(&train, 200, 1.0, true) + &Array1::from(noise(9, 200)).mapv(|v| 0.02 * v);
    let dunes = dunes_in_slice(h.view(), 1.0, true, &p()).unwrap();
    assert_eq!(dunes.len(), 2);
    for (d, t) in dunes.iter().zip(&train) {
        assert!((d.height - t.a).abs() <= tan(LEE) + 0.04);
    }
    // A flat bed has no dunes.
    let flat = Array1::from_elem(50, 1.0);
    assert!(
        dunes_in_slice(flat.view(), 1.0, true, &p())
            .unwrap()
            .is_empty()
    );
}

#[test]
fn a_gentle_hill_is_a_dune_without_slip_face() {
    // A Gaussian of amplitude 1 m and width 10 m: steepest slope 1/(10 √e) = 3.5° < 20°.
    let h = Array1::from_shape_fn(200, |i| {
        let x = i as f64 + 0.5;
        (-(x - 80.3f64).powi(2) / 200.0).exp()
    });
    let dunes = dunes_in_slice(h.view(), 1.0, false, &p()).unwrap();
    assert_eq!(dunes.len(), 1);
    assert!(dunes[0].slip_face.is_none());
    // Near its top a Gaussian is a parabola to O((x − x0)⁴/σ⁴): the crest is within 1e-3 m.
    assert!((dunes[0].crest_x - 80.3).abs() < 1e-3);
    // Trough: the inlet cell's height e^{-(79.8²)/200}, essentially 0.
    assert!((dunes[0].height - 1.0).abs() < 1e-4);
    // With a slip-face angle below its steepest slope the lee gets a "slip face".
    let low = DuneParams::new(0.1, 3.0).unwrap();
    assert!(
        dunes_in_slice(h.view(), 1.0, false, &low).unwrap()[0]
            .slip_face
            .is_some()
    );
}

/// Two dunes (3 m and 5 m, slip faces at 34°) whose windward sides carry bedforms of 0.3–0.45 m
/// relief and 4–6 m wavelength, with no slip face: sampled at dx = 2, 1, 0.5 and 0.25 m. With
/// the slip-face rule the two dunes are found on every grid, with the heights of the dunes
/// alone, and the bedforms apart; the prominence threshold alone counts a different number of
/// crests on each grid.
#[test]
fn the_slip_face_rule_finds_the_same_dunes_on_every_grid() {
    let (lee, pi) = (34f64.to_radians().tan(), std::f64::consts::PI);
    // (crest x, height, windward slope)
    let dunes = [(120.0, 3.0, 0.06), (260.0, 5.0, 0.07)];
    // (start x, length, relief): on the windward sides of both.
    let ripples = [
        (95.0, 6.0, 0.45),
        (104.0, 5.0, 0.35),
        (111.0, 4.0, 0.3),
        (230.0, 6.0, 0.4),
        (242.0, 5.0, 0.3),
    ];
    let surface = |x: f64| {
        let base = dunes
            .iter()
            .map(|&(c, h, w)| (h - (c - x).max(0.0) * w - (x - c).max(0.0) * lee).max(0.0))
            .fold(0.0, f64::max);
        let bump: f64 = ripples
            .iter()
            .filter(|&&(a, l, _)| (a..a + l).contains(&x))
            .map(|&(a, l, r)| r * (pi * (x - a) / l).sin().powi(2))
            .sum();
        base + bump
    };
    let rule = p().with_min_slip_drop(0.5);
    let mut crest_counts = Vec::new();
    for dx in [2.0, 1.0, 0.5, 0.25] {
        let n = (320.0 / dx) as usize;
        let h = Array1::from_shape_fn(n, |i| surface((i as f64 + 0.5) * dx));
        let found = bedforms_in_slice(h.view(), dx, false, &rule).unwrap();
        assert_eq!(found.dunes.len(), 2, "dx {dx}: {:?}", found.dunes);
        for (d, &(c, height, _)) in found.dunes.iter().zip(&dunes) {
            assert!((d.crest_x - c).abs() <= dx, "dx {dx}: crest {}", d.crest_x);
            assert!(
                (d.height - height).abs() <= 0.02 * height + 0.2 * dx,
                "dx {dx}: height {} vs {height}",
                d.height
            );
            assert!(d.slip_face.is_some_and(|f| f.drop() >= 0.5 * d.height));
        }
        assert!(found.superimposed.iter().all(|b| {
            b.slip_face.is_none()
                && b.prominence < 0.5
                && ripples
                    .iter()
                    .any(|&(a, l, _)| (a..a + l).contains(&b.crest_x))
        }));
        if dx <= 1.0 {
            assert_eq!(found.superimposed.len(), ripples.len(), "dx {dx}");
        }
        crest_counts.push(dunes_in_slice(h.view(), dx, false, &p()).unwrap().len());
        // The field analysis reports the same split.
        let grid = Grid::profile(n, dx, BoundaryKind::Open).unwrap();
        let field = h.clone().into_shape_with_order((1, n)).unwrap();
        let stats = analyse(&field, &grid, &rule).unwrap();
        assert_eq!(stats.slices[0], found.dunes);
        assert_eq!(stats.superimposed[0], found.superimposed);
    }
    // Without the rule the bedforms above 0.1 m count as dunes, as many as the grid resolves.
    assert!(crest_counts.iter().all(|&c| c > 2), "{crest_counts:?}");
    assert!(
        DuneParams::default()
            .with_min_slip_drop(0.0)
            .validate()
            .is_err()
    );
    assert!(
        DuneParams::default()
            .with_min_slip_drop(1.5)
            .validate()
            .is_err()
    );
    assert!(
        DuneParams::default()
            .with_min_slip_drop(f64::NAN)
            .validate()
            .is_err()
    );
}

/// A dune whose slip face is broken by a ledge (as where a smaller dune's sand piles on the
/// brink) is still a dune under the slip-face rule: every steep face of its lee counts.
#[test]
fn a_slip_face_broken_by_a_ledge_counts_whole() {
    let (up, lee) = (0.08, 34f64.to_radians().tan());
    let crest = 100.0;
    let surface = |x: f64| {
        if x <= crest {
            (6.0 - (crest - x) * up).max(0.0)
        } else if x <= crest + 1.0 / lee {
            6.0 - (x - crest) * lee
        } else if x <= crest + 1.0 / lee + 2.0 {
            5.0 // the ledge, 2 m wide, 1 m below the brink
        } else {
            (5.0 - (x - crest - 1.0 / lee - 2.0) * lee).max(0.0)
        }
    };
    for dx in [0.5, 0.25] {
        let n = (160.0 / dx) as usize;
        let h = Array1::from_shape_fn(n, |i| surface((i as f64 + 0.5) * dx));
        let found = bedforms_in_slice(h.view(), dx, false, &p().with_min_slip_drop(0.5)).unwrap();
        assert_eq!(found.dunes.len(), 1, "dx {dx}: {found:?}");
        // The first stretch of slip face alone drops less than half the height.
        let first = found.dunes[0].slip_face.unwrap();
        assert!(first.drop() < 0.5 * found.dunes[0].height, "{first:?}");
    }
}

#[test]
fn a_crest_below_min_height_above_either_side_is_not_a_dune() {
    // A sharp 0.5 m ripple (one cell at 140.5 m raised by 0.5 m) on the straight windward flank
    // of a 3 m dune: the cell downwind of it is lower by 0.5 − tan 10° (one cell of the flank's
    // rise), and the flank beyond rises higher, so its prominence is exactly 0.5 − tan 10°
    // ≈ 0.324 m: a dune for min_height = 0.2 m, not for 0.5 m.
    let big = Tri::round(150.0, 3.0);
    let h = Array1::from_shape_fn(200, |i| {
        let x = i as f64 + 0.5;
        big.h(x) + if i == 140 { 0.5 } else { 0.0 }
    });
    let many = dunes_in_slice(h.view(), 1.0, false, &DuneParams::new(0.2, 20.0).unwrap()).unwrap();
    let few = dunes_in_slice(h.view(), 1.0, false, &DuneParams::new(0.5, 20.0).unwrap()).unwrap();
    assert_eq!((many.len(), few.len()), (2, 1));
    assert!((many[0].prominence - (0.5 - tan(UP))).abs() < 1e-12);
    assert_eq!(many[0].crest_index, 140);
    assert!((few[0].crest_x - 150.0).abs() < 1e-9);
    // The big dune's upwind trough is the dip just downwind of the ripple in the first case, and
    // the bed in the second: dune height is measured from the upwind trough.
    assert!((many[1].trough_h - big.h(141.5)).abs() < 1e-12);
    assert_eq!(few[0].trough_h, 0.0);
}

#[test]
fn analyse_collects_every_row() {
    // Row 0: two dunes 1 and 3 m high, 60 m apart (periodic L = 120: spacings 60, 60); row 1:
    // flat; row 2: one 2 m dune (spacing 120).
    let grid = Grid::new(120, 3, 1.0, 1.0, BoundaryKind::Periodic, BoundaryKind::Open).unwrap();
    let rows = [
        profile(
            &[Tri::round(30.0, 1.0), Tri::round(90.0, 3.0)],
            120,
            1.0,
            true,
        ),
        Array1::zeros(120),
        profile(&[Tri::round(50.0, 2.0)], 120, 1.0, true),
    ];
    let mut h = Array2::zeros((3, 120));
    for (j, r) in rows.iter().enumerate() {
        h.row_mut(j).assign(r);
    }
    let stats = analyse(&h, &grid, &p()).unwrap();
    assert_eq!(stats.count, 3);
    assert_eq!(stats.with_slip_face, 3);
    assert!((stats.mean_height.unwrap() - 2.0).abs() < 1e-9);
    assert!((stats.max_height.unwrap() - 3.0).abs() < 1e-9);
    assert!((stats.mean_spacing.unwrap() - 80.0).abs() < 1e-9);
    assert_eq!(stats.slices[1].len(), 0);

    // The same field moved by 2.5 m in 100 s: every dune of every row at 0.025 m/s.
    let mut h1 = Array2::zeros((3, 120));
    let moved = [
        profile(
            &[Tri::round(32.5, 1.0), Tri::round(92.5, 3.0)],
            120,
            1.0,
            true,
        ),
        Array1::zeros(120),
        profile(&[Tri::round(52.5, 2.0)], 120, 1.0, true),
    ];
    for (j, r) in moved.iter().enumerate() {
        h1.row_mut(j).assign(r);
    }
    let limits = TrackParams::new(20.0, 1.0).unwrap();
    let m = migration(&h, &h1, &grid, 100.0, &p(), &limits).unwrap();
    assert_eq!(m.len(), 3);
    assert_eq!(m.iter().map(|t| t.row).collect::<Vec<_>>(), vec![0, 0, 2]);
    assert!(m.iter().all(|t| (t.tracked.velocity - 0.025).abs() < 1e-12));

    // A field with no dunes has no statistics.
    let stats = analyse(&Array2::zeros((3, 120)), &grid, &p()).unwrap();
    assert_eq!(
        (stats.count, stats.mean_height, stats.mean_spacing),
        (0, None, None)
    );
}

fn dune_at(x: f64, height: f64) -> dunefield::analysis::Dune {
    let h = profile(&[Tri::round(x, height)], 100, 1.0, true);
    dunes_in_slice(h.view(), 1.0, true, &p()).unwrap()[0]
}

#[test]
fn tracking_matches_the_nearest_crest_upwind() {
    // Before: crests at 20 and 60; after: at 25 and 64 (moved 5 and 4 m) plus a new one at 80.
    // With max_shift 10 the new crest has nothing within 10 m upwind (60 is 20 m away).
    let before = [dune_at(20.0, 1.0), dune_at(60.0, 2.0)];
    let after = [dune_at(25.0, 1.0), dune_at(64.0, 2.0), dune_at(80.0, 1.0)];
    let t = track(
        &before,
        &after,
        1.0,
        100.0,
        true,
        &TrackParams::new(10.0, 0.0).unwrap(),
    )
    .unwrap();
    let pairs: Vec<(usize, usize)> = t.iter().map(|t| (t.before, t.after)).collect();
    assert_eq!(pairs, vec![(0, 0), (1, 1)]);
    assert!((t[0].displacement - 5.0).abs() < 1e-9 && (t[1].displacement - 4.0).abs() < 1e-9);
    // A crest 0.2 m upwind of its old position (jitter) needs max_back.
    let after = [dune_at(19.8, 1.0)];
    let strict = track(
        &before,
        &after,
        1.0,
        100.0,
        true,
        &TrackParams::new(10.0, 0.0).unwrap(),
    );
    assert!(strict.unwrap().is_empty());
    let loose = track(
        &before,
        &after,
        1.0,
        100.0,
        true,
        &TrackParams::new(10.0, 0.5).unwrap(),
    );
    assert!((loose.unwrap()[0].displacement + 0.2).abs() < 1e-9);
    // Two crests claiming one: the nearer keeps it.
    let after = [dune_at(22.0, 0.5), dune_at(27.0, 0.5)];
    let t = track(
        &before[..1],
        &after,
        1.0,
        100.0,
        false,
        &TrackParams::new(10.0, 0.0).unwrap(),
    )
    .unwrap();
    assert_eq!(t.len(), 1);
    assert_eq!((t[0].before, t[0].after), (0, 0));
    // Across the boundary: 95 → 3 is +8 m on a periodic slice, but −92 m on an open one.
    let (b, a) = ([dune_at(95.0, 1.0)], [dune_at(3.0, 1.0)]);
    let lim = TrackParams::new(10.0, 0.0).unwrap();
    let t = track(&b, &a, 2.0, 100.0, true, &lim).unwrap();
    assert!((t[0].velocity - 4.0).abs() < 1e-9);
    assert!(track(&b, &a, 2.0, 100.0, false, &lim).unwrap().is_empty());
}

fn bad<T>(r: Result<T, Error>) -> bool {
    matches!(r, Err(Error::BadParameter { .. }))
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let h = profile(&[Tri::round(50.0, 1.0)], 100, 1.0, false);
    for dx in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(bad(dunes_in_slice(h.view(), dx, false, &p())));
    }
    for (mh, deg) in [
        (0.0, 20.0),
        (-1.0, 20.0),
        (f64::NAN, 20.0),
        (0.1, 0.0),
        (0.1, 90.0),
    ] {
        assert!(DuneParams::new(mh, deg).is_err());
        let params = DuneParams {
            min_height: mh,
            slip_slope_deg: deg,
            ..p()
        };
        assert!(bad(dunes_in_slice(h.view(), 1.0, false, &params)));
    }
    let empty = Array1::<f64>::zeros(0);
    assert!(bad(dunes_in_slice(empty.view(), 1.0, true, &p())));
    let mut nan = h.clone();
    nan[17] = f64::NAN;
    assert!(matches!(
        dunes_in_slice(nan.view(), 1.0, false, &p()),
        Err(Error::NonFinite {
            field: "h",
            j: 0,
            i: 17,
            ..
        })
    ));
    // Tiny slices are fine and have no dunes (open) or at most one (periodic).
    for n in 1..4 {
        let h = Array1::from_shape_fn(n, |i| i as f64);
        assert!(
            dunes_in_slice(h.view(), 1.0, false, &p())
                .unwrap()
                .is_empty()
        );
        assert!(dunes_in_slice(h.view(), 1.0, true, &p()).unwrap().len() <= 1);
    }
    let grid = Grid::profile(100, 1.0, BoundaryKind::Open).unwrap();
    assert!(matches!(
        analyse(&Array2::zeros((2, 100)), &grid, &p()),
        Err(Error::ShapeMismatch { .. })
    ));
    let mut field = Array2::zeros((1, 100));
    field[[0, 3]] = f64::INFINITY;
    assert!(matches!(
        analyse(&field, &grid, &p()),
        Err(Error::NonFinite { j: 0, i: 3, .. })
    ));
    let d = dunes_in_slice(h.view(), 1.0, false, &p()).unwrap();
    let lim = TrackParams::new(10.0, 0.0).unwrap();
    for dt in [0.0, -1.0, f64::NAN] {
        assert!(bad(track(&d, &d, dt, 100.0, true, &lim)));
    }
    assert!(bad(track(&d, &d, 1.0, 0.0, true, &lim)));
    assert!(TrackParams::new(0.0, 0.0).is_err() && TrackParams::new(1.0, -1.0).is_err());
    let wide = TrackParams::new(80.0, 20.0).unwrap();
    assert!(bad(track(&d, &d, 1.0, 100.0, true, &wide)));
    assert!(track(&d, &d, 1.0, 100.0, false, &wide).is_ok());
}

/// A random train on a periodic slice: `n` cells of `dx`, dunes of random height and shape at
/// random, non-overlapping places.
fn trains() -> impl Strategy<Value = (Vec<Tri>, usize, f64)> {
    (60usize..300, 0.5f64..2.0, 1usize..5, any::<u64>()).prop_map(|(n, dx, k, seed)| {
        let l = n as f64 * dx;
        let r = noise(seed, 3 * k);
        let slot = l / k as f64;
        let dunes = (0..k)
            .map(|m| {
                // A dune of height a is ≈ 7.2 a long: keep it inside its slot.
                let a = (0.3 + 0.7 * (r[3 * m] + 1.0) / 2.0) * slot / 9.0;
                let xa = m as f64 * slot + slot * (0.6 + 0.1 * r[3 * m + 1]);
                let c = if r[3 * m + 2] > 0.0 { 0.05 / dx } else { 0.0 };
                Tri { xa, a, c }
            })
            .collect();
        (dunes, n, dx)
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// Translation invariance: rolling a periodic slice by `s` whole cells moves every crest by
    /// exactly `s dx` (mod L, to round-off) and changes no height.
    #[test]
    fn rolling_a_periodic_slice_shifts_every_crest(
        (train, n, dx) in trains(),
        s in 0usize..400,
        lines in any::<bool>(),
    ) {
        let s = s % n;
        let fit = if lines { CrestFit::Lines } else { CrestFit::Parabola };
        let params = p().with_crest_fit(fit);
        let h = profile(&train, n, dx, true);
        let rolled = Array1::from_shape_fn(n, |i| h[(i + n - s) % n]);
        let l = n as f64 * dx;
        let a = dunes_in_slice(h.view(), dx, true, &params).unwrap();
        let b = dunes_in_slice(rolled.view(), dx, true, &params).unwrap();
        prop_assert_eq!(a.len(), b.len());
        prop_assert!(!a.is_empty());
        for d in &a {
            let want = (d.crest_x + s as f64 * dx) % l;
            let m = b.iter().find(|e| {
                let gap = (e.crest_x - want).abs();
                gap.min(l - gap) < 1e-9 * l
            });
            prop_assert!(m.is_some(), "crest {} + {} not found in {:?}", d.crest_x, s, b);
            let m = m.unwrap();
            prop_assert_eq!(m.crest_h, d.crest_h);
            prop_assert_eq!(m.height, d.height);
            prop_assert_eq!(m.crest_index, (d.crest_index + s) % n);
            prop_assert_eq!(m.slip_face.is_some(), d.slip_face.is_some());
        }
    }

    /// On any surface the slip-face rule sorts every crest into dunes or superimposed bedforms:
    /// together they are the crests of the prominence rule, each dune has a slip face, the
    /// dunes are the same on the slice rolled by whole cells (periodic).
    #[test]
    fn the_slip_face_rule_sorts_every_crest(
        v in proptest::collection::vec(0.0f64..2.0, 1..200),
        periodic in any::<bool>(),
        f in 0.05f64..1.0,
        s in 0usize..200,
    ) {
        let h = Array1::from(v);
        let n = h.len();
        let all = dunes_in_slice(h.view(), 1.0, periodic, &p()).unwrap();
        let sorted = bedforms_in_slice(h.view(), 1.0, periodic, &p().with_min_slip_drop(f)).unwrap();
        prop_assert_eq!(sorted.dunes.len() + sorted.superimposed.len(), all.len());
        let mut crests: Vec<usize> = sorted
            .dunes
            .iter()
            .chain(&sorted.superimposed)
            .map(|d| d.crest_index)
            .collect();
        crests.sort_unstable();
        let mut want: Vec<usize> = all.iter().map(|d| d.crest_index).collect();
        want.sort_unstable();
        prop_assert_eq!(crests, want);
        prop_assert!(sorted.dunes.iter().all(|d| d.slip_face.is_some()));
        if periodic {
            let s = s % n;
            let rolled = Array1::from_shape_fn(n, |i| h[(i + n - s) % n]);
            let r = bedforms_in_slice(rolled.view(), 1.0, true, &p().with_min_slip_drop(f))
                .unwrap();
            let mut a: Vec<usize> = sorted.dunes.iter().map(|d| (d.crest_index + s) % n).collect();
            let mut b: Vec<usize> = r.dunes.iter().map(|d| d.crest_index).collect();
            a.sort_unstable();
            b.sort_unstable();
            prop_assert_eq!(a, b);
        }
    }

    /// On any surface, every dune stands at least min_height above its upwind trough and has a
    /// prominence of at least min_height, and the dunes come in order of crest position.
    #[test]
    fn every_dune_is_significant(
        v in proptest::collection::vec(0.0f64..2.0, 1..200),
        periodic in any::<bool>(),
        min_height in 0.05f64..1.5,
    ) {
        let h = Array1::from(v);
        let params = DuneParams::new(min_height, 20.0).unwrap();
        let dunes = dunes_in_slice(h.view(), 1.0, periodic, &params).unwrap();
        let hmax = h.iter().copied().fold(f64::MIN, f64::max);
        for d in &dunes {
            prop_assert!(d.height >= min_height * (1.0 - 1e-12));
            prop_assert!(d.prominence >= min_height);
            prop_assert!(d.crest_h >= h[d.crest_index] && d.crest_h <= hmax + 1.0);
            prop_assert!(d.crest_x >= 0.0 && (!periodic || d.crest_x < h.len() as f64));
        }
        prop_assert!(dunes.windows(2).all(|w| w[0].crest_x <= w[1].crest_x));
    }
}

mod bagnold {
    use dunefield::analysis::bagnold_fit;

    fn law(phi: f64, c: f64) -> Vec<(f64, f64)> {
        (0..30)
            .map(|k| {
                let h = 0.6 + 0.9 * k as f64;
                (h, phi / (h + c))
            })
            .collect()
    }

    /// Points exactly on the law give back its Φ and C, for C of either sign.
    #[test]
    fn recovers_the_law_it_was_given() {
        for (phi, c) in [(454.5, 0.45), (833.3, 1.08), (200.0, -0.4), (1000.0, 12.0)] {
            let fit = bagnold_fit(&law(phi, c)).unwrap();
            assert!(
                (fit.phi - phi).abs() <= 1e-6 * phi,
                "Φ {} for {phi}",
                fit.phi
            );
            assert!(
                (fit.c - c).abs() <= 1e-6 * (1.0 + c.abs()),
                "C {} for {c}",
                fit.c
            );
            assert!(fit.r2 > 1.0 - 1e-12);
        }
    }

    /// On scattered points the fit's residual in v is no larger than that of any (Φ, C) of a
    /// dense grid around it (a direct check that it is the least-squares minimum).
    #[test]
    fn is_the_least_squares_minimum() {
        let pts: Vec<(f64, f64)> = law(454.5, 0.45)
            .iter()
            .enumerate()
            .map(|(k, &(h, v))| (h, v * (1.0 + 0.2 * ((k * 7919 % 13) as f64 / 13.0 - 0.5))))
            .collect();
        let s = |phi: f64, c: f64| -> f64 {
            pts.iter().map(|&(h, v)| (v - phi / (h + c)).powi(2)).sum()
        };
        let fit = bagnold_fit(&pts).unwrap();
        let best = s(fit.phi, fit.c);
        for i in -50..=50 {
            for j in -50..=50 {
                let phi = fit.phi * (1.0 + 0.004 * i as f64);
                let c = fit.c + 0.01 * j as f64;
                if pts.iter().all(|p| p.0 + c > 0.0) {
                    assert!(s(phi, c) >= best * (1.0 - 1e-9), "({phi}, {c}) fits better");
                }
            }
        }
    }

    /// A crest that barely moved (v ≈ 0) does not wreck the fit, as it does a linear fit of 1/v.
    #[test]
    fn a_stalled_crest_does_not_dominate() {
        let mut pts = law(454.5, 0.45);
        pts.push((23.0, 1e-6));
        let fit = bagnold_fit(&pts).unwrap();
        assert!((fit.phi - 454.5).abs() < 0.05 * 454.5, "Φ {}", fit.phi);
    }

    #[test]
    fn too_few_or_degenerate_points_give_no_fit() {
        assert!(bagnold_fit(&[]).is_none());
        assert!(bagnold_fit(&[(1.0, 2.0), (2.0, 1.0)]).is_none());
        assert!(bagnold_fit(&[(2.0, 1.0), (2.0, 1.5), (2.0, 0.5)]).is_none());
        assert!(bagnold_fit(&[(1.0, f64::NAN), (2.0, -1.0), (-1.0, 3.0), (4.0, 1.0)]).is_none());
    }
}

/// A sinusoid moved by a whole number of cells, over windows of whole periods: the misfit
/// `E(s) ∝ 1 − cos(k (s − 7))` is symmetric about the shift, so its parabola's vertex is the
/// shift itself (up to round-off), in either direction and with a window that wraps around the
/// slice's ends.
#[test]
fn a_sinusoid_moved_by_whole_cells_gives_the_shift_exactly() {
    let n = 200;
    let k = std::f64::consts::TAU / 50.0;
    let wave = |x: f64| 3.0 + (k * x).sin();
    let earlier = Array1::from_shape_fn(n, |i| wave(i as f64));
    for shift in [7.0, -7.0, 0.0] {
        let later = Array1::from_shape_fn(n, |i| wave(i as f64 - shift));
        for cells in [0..n as isize, -50..50, 150..250] {
            let s = profile_shift(earlier.view(), later.view(), cells.clone(), 20).unwrap();
            assert!((s - shift).abs() < 1e-9, "{shift} over {cells:?}: {s}");
        }
    }
}

/// A smooth dune (a Gaussian hill on a bed) moved by a fraction of a cell, each way: recovered
/// to a few hundredths of a cell, whatever the rest of the slice holds (a second hill outside
/// the window moved the other way).
#[test]
fn a_smooth_dune_moved_by_a_fraction_of_a_cell_is_recovered() {
    let n = 256;
    let hill = |x: f64, c: f64| 3.0 * (-((x - c) / 12.0).powi(2)).exp();
    for shift in [4.3, -2.7, 0.45, 9.5] {
        let earlier =
            Array1::from_shape_fn(n, |i| 2.0 + hill(i as f64, 100.0) + hill(i as f64, 200.0));
        let later = Array1::from_shape_fn(n, |i| {
            2.0 + hill(i as f64 - shift, 100.0) + hill(i as f64 + 5.0, 200.0)
        });
        let s = profile_shift(earlier.view(), later.view(), 60..140, 20).unwrap();
        assert!((s - shift).abs() < 0.05, "{shift}: {s}");
    }
}

#[test]
fn profile_shift_rejects_bad_input() {
    let a = Array1::from_elem(64, 1.0);
    let b = Array1::from_elem(63, 1.0);
    let bad = |r: Result<f64, Error>, name: &str| match r {
        Err(Error::BadParameter { name: got, .. }) => assert_eq!(got, name),
        other => panic!("{name}: {other:?}"),
    };
    bad(profile_shift(a.view(), b.view(), 0..10, 5), "later.len()");
    bad(profile_shift(a.view(), a.view(), 10..10, 5), "cells");
    bad(profile_shift(a.view(), a.view(), 0..10, 32), "max_shift");
    let empty = Array1::<f64>::zeros(0);
    bad(
        profile_shift(empty.view(), empty.view(), 0..1, 0),
        "earlier.len()",
    );
    let mut nan = a.clone();
    nan[5] = f64::NAN;
    match profile_shift(a.view(), nan.view(), 0..10, 5) {
        Err(Error::NonFinite {
            field: "later",
            i: 5,
            ..
        }) => {}
        other => panic!("NaN: {other:?}"),
    }
}
