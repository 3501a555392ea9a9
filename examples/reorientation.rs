//! A transverse dune under a wind turned from its crest normal re-orients towards the new
//! normal.
//!
//! A straight dune ridge of finite length (`--length`, its crest along y, a Gaussian cross
//! section `--height` high) lies on bare non-erodible ground in a doubly periodic domain, and a
//! constant wind blows at `--turn` degrees from its crest normal (+x). With `--open-sides` the
//! domain is open in y and the ridge spans it, its ends at the open edges; sand enters through
//! the upwind edges at `--influx` (kg/m/s along the wind), or with `--recycle` the sand that
//! leaves through the downwind lateral edge comes back through the upwind one (a boundary
//! condition written in this example). Every `--sample-days`
//! the crest line is found (in each row the highest crest of `analysis::dunes_in_slice`, at
//! its sub-cell position; rows whose crest is lower than half the dune's height are left out) and fitted by a straight line `x = a + b y` (least squares); the crest normal
//! points at `atan(−b)` from +x. A dune that follows the wind turns that angle towards the
//! wind's direction.
//!
//! ```sh
//! cargo run --release --example reorientation                 # 20° turn, 120 days, bare ground
//! cargo run --release --example reorientation -- --quick      # 40 days
//! cargo run --release --example reorientation -- --bed 0.5    # the dune on a 0.5 m sand bed
//! cargo run --release --example reorientation -- --open-sides # across a channel open in y
//! cargo run --release --example reorientation -- --help
//! ```
//!
//! Writes into the output folder it names: `angle.csv` (day, crest normal, crest height,
//! fitted rows, and the crest normal and coherence of the relief's spectrum,
//! `analysis::crest_orientation`) and `reorientation.png` (the reliefs at the start and the end, and the crest
//! normal against time with the wind's direction).

use std::error::Error as StdError;
use std::fmt::Write as _;
use std::fs;
use std::path::PathBuf;

use clap::Parser;
use dunefield::analysis::{DuneParams, crest_orientation, dunes_in_slice};
use dunefield::forcing::ConstantWind;
use dunefield::standard::{StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::{Boundary, DAY, Ledger, State};
use ndarray::Array2;
use plotters::prelude::*;

mod common;

/// A finite transverse dune under a wind turned from its crest normal.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Angle between the wind and the crest normal, degrees.
    #[arg(long, default_value_t = 20.0)]
    turn: f64,
    /// Shear velocity, m/s.
    #[arg(long, default_value_t = 0.45)]
    u_star: f64,
    /// Dune height, m.
    #[arg(long, default_value_t = 3.0)]
    height: f64,
    /// Crest length, m.
    #[arg(long, default_value_t = 80.0)]
    length: f64,
    /// Depth of a flat sand bed under the dune, m (0: bare ground around it).
    #[arg(long, default_value_t = 0.0)]
    bed: f64,
    /// Open lateral edges (y): the ridge spans the domain's width, its ends at the open edges,
    /// and sand enters through the edge the wind comes from with `--influx`.
    #[arg(long)]
    open_sides: bool,
    /// With `--open-sides`: the influx along the wind through the upwind edges, kg/m/s.
    #[arg(long, default_value_t = 0.0)]
    influx: f64,
    /// With `--open-sides`: the sand that leaves through the downwind lateral edge enters
    /// through the upwind one, column by column (the ridge is fed as a longer ridge would be,
    /// while its two ends move freely).
    #[arg(long)]
    recycle: bool,
    /// The same turn in the other frame: the wind along +x and the ridge turned by `--turn`
    /// (its crest normal at −turn from +x). Angles are then reported against the wind too.
    #[arg(long)]
    turn_ridge: bool,
    /// Domain, m along x and y (periodic), with 1 m cells.
    #[arg(long, value_delimiter = ',', default_values_t = vec![192.0, 128.0])]
    domain: Vec<f64>,
    /// Simulated days.
    #[arg(long, default_value_t = 120.0)]
    days: f64,
    /// Days between samples.
    #[arg(long, default_value_t = 5.0)]
    sample_days: f64,
    /// 40 days.
    #[arg(long)]
    quick: bool,
    /// Output folder.
    #[arg(long, default_value = "output/reorientation")]
    out: PathBuf,
}

/// A boundary written outside the crate: the flux that left through the y edge the wind blows
/// towards in the last step enters, in each column, through the edge it comes from.
struct Recycle;

impl Boundary for Recycle {
    fn name(&self) -> &'static str {
        "recycled lateral flux"
    }

    fn before_step(&mut self, state: &mut State, _dt: f64) -> Result<Ledger, dunefield::Error> {
        let ny = state.grid().ny();
        let towards_top = state.wind.direction.sin() >= 0.0;
        for i in 0..state.grid().nx() {
            let out = if towards_top {
                state.qy[[ny, i]]
            } else {
                -state.qy[[0, i]]
            };
            state.inflow_y[i] = out.max(0.0);
        }
        // Sand entering through `inflow_y` is counted by the surface update.
        Ok(Ledger::default())
    }
}

/// The crest normal (degrees from +x), the mean crest height and the number of rows fitted.
fn crest_normal(state: &State) -> Option<(f64, f64, usize)> {
    let g = state.grid();
    let ny = g.ny();
    // The level around the dune: the lowest point of the surface.
    let bed = state.h.iter().copied().fold(f64::INFINITY, f64::min);
    let top = state.h.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut pts = Vec::new();
    for j in 0..ny {
        // The row's highest crest, at its sub-cell position (`analysis`).
        let dunes = dunes_in_slice(state.h.row(j), g.dx(), true, &DuneParams::default()).ok()?;
        let Some(crest) = dunes.iter().max_by(|a, b| a.crest_h.total_cmp(&b.crest_h)) else {
            continue;
        };
        if crest.crest_h - bed < 0.5 * (top - bed) {
            continue;
        }
        pts.push((g.y(j), crest.crest_x, crest.crest_h));
    }
    if pts.len() < 3 {
        return None;
    }
    // The crest crosses the periodic x edge: unwrap around the first point.
    let lx = g.length_x();
    let x0 = pts[0].1;
    for p in &mut pts {
        p.1 -= lx * ((p.1 - x0) / lx).round();
    }
    let fit = common::linear_fit(&pts.iter().map(|p| (p.0, p.1)).collect::<Vec<_>>())?;
    let mean_h = pts.iter().map(|p| p.2).sum::<f64>() / pts.len() as f64;
    Some(((-fit.slope).atan().to_degrees(), mean_h, pts.len()))
}

fn main() -> Result<(), Box<dyn StdError>> {
    let mut args = Args::parse();
    if args.quick {
        args.days = 40.0;
    }
    common::check_non_negative(&[("bed", args.bed), ("influx", args.influx)])?;
    common::check_positive(&[
        ("u-star", args.u_star),
        ("height", args.height),
        ("length", args.length),
        ("days", args.days),
        ("sample-days", args.sample_days),
    ])?;
    let [lx, ly] = args.domain[..] else {
        return Err("--domain takes two lengths, x,y".into());
    };
    if !(lx.is_finite() && ly.is_finite()) || lx < 16.0 || (!args.open_sides && args.length >= ly) {
        return Err(
            "--domain must be finite, at least 16 m along x, and longer than --length along y"
                .into(),
        );
    }
    let p = BoundaryKind::Periodic;
    let y_kind = if args.open_sides {
        BoundaryKind::Open
    } else {
        p
    };
    let grid = Grid::new(
        lx.round() as usize,
        ly.round() as usize,
        1.0,
        1.0,
        p,
        y_kind,
    )?;
    // With open sides the ridge spans the domain: no rounded ends.
    let length = if args.open_sides {
        4.0 * ly
    } else {
        args.length
    };
    if args.turn_ridge && args.open_sides {
        return Err("--turn-ridge takes a finite ridge (no --open-sides)".into());
    }
    // The wind's direction and the crest normal's, from +x.
    let (wind_deg, normal_deg) = if args.turn_ridge {
        (0.0, -args.turn)
    } else {
        (args.turn, 0.0)
    };
    // The ridge: crest normal at `normal_deg`, centred at (lx/4, ly/2), Gaussian across
    // (σ = 2 h), its ends rounded.
    let (xc, yc, sigma) = (0.25 * lx, 0.5 * ly, 2.0 * args.height);
    let (sn, cn) = normal_deg.to_radians().sin_cos();
    let h = Array2::from_shape_fn(grid.shape(), |(j, i)| {
        let (dx, dy) = (grid.x(i) - xc, grid.y(j) - yc);
        // Across the crest (along its normal) and along it.
        let (x, y) = (xc + dx * cn + dy * sn, yc - dx * sn + dy * cn);
        let along = ((y - yc).abs() - 0.5 * length + 10.0).max(0.0) / 10.0;
        let end = if along >= 1.0 {
            0.0
        } else {
            (0.5 * std::f64::consts::PI * along).cos().powi(2)
        };
        args.bed + args.height * (-(x - xc).powi(2) / (2.0 * sigma * sigma)).exp() * end
    });
    let mut state = State::from_arrays(&grid, h, Array2::zeros(grid.shape()))?;
    let direction = wind_deg.to_radians();
    let params = StandardParams {
        u_star: args.u_star,
        influx: args.influx,
        ..StandardParams::default()
    };
    let mut model = standard_model(&grid, &params)?;
    if args.recycle {
        if !args.open_sides {
            return Err("--recycle needs --open-sides".into());
        }
        model = model.with_boundary(Recycle);
    }
    model.replace("wind", ConstantWind::towards(args.u_star, direction)?)?;
    model.init(&state)?;
    fs::create_dir_all(&args.out)?;
    println!("writing into {}", args.out.display());
    let start = state.h.clone();
    let mut csv =
        String::from("day,crest_normal_deg,crest_height_m,rows,spectral_normal_deg,coherence\n");
    let mut series = Vec::new();
    let mut spectral = Vec::new();
    let bar = common::time_bar(args.days * DAY)?;
    let mut day = 0.0;
    loop {
        if let Some((angle, crest, rows)) = crest_normal(&state) {
            // The orientation of the relief as a whole (all its crests, whatever their shape).
            let o = crest_orientation(&state.h, &grid)?;
            writeln!(
                csv,
                "{day},{angle:.3},{crest:.4},{rows},{:.3},{:.3}",
                o.normal_deg, o.coherence
            )?;
            series.push((day, angle));
            spectral.push((day, o.normal_deg));
        }
        if day >= args.days - 1e-9 {
            break;
        }
        day = (day + args.sample_days).min(args.days);
        model.run_until(&mut state, day * DAY)?;
        bar.set_position(state.time.min(args.days * DAY) as u64);
    }
    bar.finish();
    fs::write(args.out.join("angle.csv"), csv)?;
    for (d, a) in series.iter().step_by((series.len() / 8).max(1)) {
        println!(
            "day {d:5.0}: crest normal {a:6.2}° (wind {wind_deg:.1}°, {:+.2}° from it)",
            a - wind_deg
        );
    }
    if let Some((d, a)) = series.last() {
        println!(
            "day {d:5.0}: crest normal {a:6.2}° (wind {wind_deg:.1}°, {:+.2}° from it)",
            a - wind_deg
        );
    }
    plot(&args, wind_deg, &start, &state, &series, &spectral)?;
    Ok(())
}

/// The reliefs at the start and the end, and the crest normal against time.
fn plot(
    args: &Args,
    wind_deg: f64,
    start: &Array2<f64>,
    end: &State,
    series: &[(f64, f64)],
    spectral: &[(f64, f64)],
) -> Result<(), Box<dyn StdError>> {
    let path = args.out.join("reorientation.png");
    let root = BitMapBackend::new(&path, (1200, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let (maps, right) = root.split_horizontally(760);
    let (a, b) = maps.split_horizontally(380);
    let g = *end.grid();
    for (area, h, title) in [
        (&a, start, "start".to_string()),
        (&b, &end.h, format!("day {:.0}", args.days)),
    ] {
        let mut c = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(36)
            .build_cartesian_2d(0.0..g.length_x(), 0.0..g.length_y())?;
        c.configure_mesh().disable_mesh().draw()?;
        let top = args.height.max(h.iter().copied().fold(0.0, f64::max));
        let (ny, nx) = g.shape();
        c.draw_series(
            (0..ny)
                .flat_map(|j| (0..nx).map(move |i| (j, i)))
                .map(|(j, i)| {
                    let v = (h[[j, i]] / top).clamp(0.0, 1.0);
                    let colour = if h[[j, i]] <= 1e-3 {
                        RGBColor(235, 235, 235)
                    } else {
                        let c = |x: f64| (x * 255.0) as u8;
                        RGBColor(c(0.95 - 0.45 * v), c(0.8 - 0.5 * v), c(0.5 - 0.35 * v))
                    };
                    let (x, y) = (g.x(i) - 0.5, g.y(j) - 0.5);
                    Rectangle::new([(x, y), (x + 1.0, y + 1.0)], colour.filled())
                }),
        )?;
    }
    let angles = series.iter().chain(spectral).map(|p| p.1);
    let lo = angles.clone().fold(-2.0f64, f64::min) - 2.0;
    let hi = angles.fold((wind_deg * 1.3).max(5.0), f64::max) + 2.0;
    let mut t = ChartBuilder::on(&right)
        .caption("Crest normal against time", ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(46)
        .build_cartesian_2d(0.0..args.days, lo..hi)?;
    t.configure_mesh()
        .x_desc("time (days)")
        .y_desc("crest normal (° from +x)")
        .draw()?;
    t.draw_series(LineSeries::new(
        [(0.0, wind_deg), (args.days, wind_deg)],
        BLUE.stroke_width(1),
    ))?
    .label("wind direction")
    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    t.draw_series(LineSeries::new(series.iter().copied(), RED.stroke_width(2)))?
        .label("crest normal (fitted crest line)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
    t.draw_series(LineSeries::new(
        spectral.iter().copied(),
        GREEN.stroke_width(1),
    ))?
    .label("crest normal (spectrum of the relief)")
    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], GREEN));
    t.configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
