//! `dunefield`: runs case files.
//!
//! ```sh
//! dunefield run cases/transverse_dune.toml
//! dunefield run cases/transverse_dune.toml --set model.u_star=0.5 --set run.duration='"2 yr"'
//! dunefield resume output/transverse_dune/checkpoint
//! dunefield sweep cases/transverse_dune.toml --vary model.u_star=0.4,0.45,0.5 --out sweep
//! ```

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use dunefield::case::{Case, Progress, Run};
use dunefield::{DAY, Error, YEAR};

/// Runs dunefield case files (TOML): the model, its initial surface, wind, duration and
/// outputs in one file.
#[derive(Parser, Debug)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Runs a case file; writes case.toml, snapshots.nc and series.csv into its output folder.
    Run {
        /// The case file.
        case: PathBuf,
        /// Overrides a key of the case: `--set grid.dx=0.5` (the value is read as TOML; a bare
        /// word is a string). Repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Checks the case and prints it with every default filled in, without running it.
        #[arg(long)]
        check: bool,
    },
    /// Resumes a run from its checkpoint folder (`<output>/checkpoint`), bit for bit.
    Resume {
        /// The checkpoint folder.
        checkpoint: PathBuf,
        /// Overrides a key of the run's case.toml, e.g. a longer `run.duration`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Expands a case over a grid of parameter values into one case file per combination
    /// (for GNU parallel or a Slurm job array; see docs/cases.md), and an index `sweep.csv`.
    Sweep {
        /// The base case file.
        case: PathBuf,
        /// A key and its values: `--vary model.u_star=0.4,0.45,0.5`. Repeatable: the cases
        /// are every combination.
        #[arg(long = "vary", value_name = "KEY=V1,V2,...", required = true)]
        vary: Vec<String>,
        /// Overrides a key of the base case for every case of the sweep. Repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Folder for the case files; each case writes its outputs to `<out>/<name>/`.
        #[arg(long, default_value = "sweep")]
        out: PathBuf,
    },
}

fn split(kv: &str) -> Result<(&str, &str), String> {
    kv.split_once('=')
        .map(|(k, v)| (k.trim(), v.trim()))
        .ok_or_else(|| format!("--set/--vary {kv:?}: expected KEY=VALUE"))
}

fn pairs(set: &[String]) -> Result<Vec<(&str, &str)>, String> {
    set.iter().map(|s| split(s)).collect()
}

/// Progress on a terminal (one line, rewritten), plain log lines every 30 s otherwise.
struct Reporter {
    terminal: bool,
    start: Instant,
    last: Instant,
}

impl Reporter {
    fn new() -> Self {
        let now = Instant::now();
        Reporter {
            terminal: std::io::stderr().is_terminal(),
            start: now,
            last: now,
        }
    }

    fn line(p: &Progress, wall: Duration) -> String {
        format!(
            "t = {:.3} yr of {:.3} ({:.1} %), {} steps, last step {:.2} h, {} snapshots, {:.0} s",
            p.time / YEAR,
            p.end / YEAR,
            100.0 * p.time / p.end.max(f64::MIN_POSITIVE),
            p.steps,
            p.dt / 3600.0,
            p.snapshots,
            wall.as_secs_f64()
        )
    }

    fn report(&mut self, p: &Progress) {
        let every = if self.terminal {
            Duration::from_millis(200)
        } else {
            Duration::from_secs(30)
        };
        if self.last.elapsed() < every {
            return;
        }
        self.last = Instant::now();
        let line = Reporter::line(p, self.start.elapsed());
        if self.terminal {
            eprint!("\r{line}\x1b[K");
        } else {
            eprintln!("{line}");
        }
    }

    fn done(&self, p: &Progress) {
        if self.terminal {
            eprint!("\r\x1b[K");
        }
        eprintln!("done: {}", Reporter::line(p, self.start.elapsed()));
    }
}

fn run(mut run: Run) -> Result<(), Error> {
    let c = run.case();
    eprintln!(
        "{}: {} x {} cells of {} m, {:.3} yr ({:.1} d), writing to {}",
        c.name,
        c.grid.nx,
        c.grid.ny,
        c.grid.dx,
        c.run.duration.0 / YEAR,
        c.run.duration.0 / DAY,
        run.dir().display()
    );
    let mut reporter = Reporter::new();
    run.run(|p| reporter.report(p))?;
    reporter.done(&run.progress());
    Ok(())
}

/// Writes one case file per combination of the `vary` values into `out`.
fn sweep(
    base: &Path,
    vary: &[String],
    set: &[String],
    out: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let fixed = pairs(set)?;
    let base_case = Case::load(base, &fixed)?;
    let mut axes: Vec<(&str, Vec<&str>)> = Vec::new();
    for v in vary {
        let (k, values) = split(v)?;
        let values: Vec<&str> = values.split(',').map(str::trim).collect();
        if values.iter().any(|v| v.is_empty()) {
            return Err(format!("--vary {v:?}: an empty value").into());
        }
        axes.push((k, values));
    }
    std::fs::create_dir_all(out)?;
    let total: usize = axes.iter().map(|(_, v)| v.len()).product();
    let mut index = csv::Writer::from_path(out.join("sweep.csv"))?;
    let mut header = vec!["case".to_string()];
    header.extend(axes.iter().map(|(k, _)| k.to_string()));
    index.write_record(&header)?;
    for n in 0..total {
        let mut rest = n;
        let mut overrides: Vec<(&str, &str)> = Vec::new();
        for (k, values) in axes.iter().rev() {
            overrides.push((k, values[rest % values.len()]));
            rest /= values.len();
        }
        overrides.reverse();
        let name = format!("{}_{n:03}", base_case.name);
        let dir = out.join(&name);
        let dir_text = dir.to_string_lossy().into_owned();
        let dir_value = toml::Value::String(dir_text).to_string();
        let name_value = toml::Value::String(name.clone()).to_string();
        let mut all = fixed.clone();
        all.extend_from_slice(&overrides);
        all.push(("name", &name_value));
        all.push(("output.dir", &dir_value));
        let case = Case::load(base, &all)?;
        let file = out.join(format!("{name}.toml"));
        std::fs::write(&file, case.to_toml())?;
        let mut row = vec![file.to_string_lossy().into_owned()];
        row.extend(overrides.iter().map(|(_, v)| v.to_string()));
        index.write_record(&row)?;
    }
    index.flush()?;
    eprintln!(
        "wrote {total} case files and sweep.csv to {}",
        out.display()
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result: Result<(), Box<dyn std::error::Error>> = (|| match &cli.command {
        Command::Run { case, set, check } => {
            let case = Case::load(case, &pairs(set)?)?;
            if *check {
                print!("{}", case.to_toml());
                return Ok(());
            }
            Ok(run(Run::new(case)?)?)
        }
        Command::Resume { checkpoint, set } => Ok(run(Run::resume(checkpoint, &pairs(set)?)?)?),
        Command::Sweep {
            case,
            vary,
            set,
            out,
        } => sweep(case, vary, set, out),
    })();
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
