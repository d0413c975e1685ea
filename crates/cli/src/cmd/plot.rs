//! `rtarm plot`: columns of a CSV file with a header row (rtarmd's
//! telemetry, `rtarm simulate --csv`, a script's table) as a PNG line
//! plot, drawn by rtarm-plot. This reads the CSV and names what is wrong
//! and where; the drawing is the library's.

use std::fmt::Write as _;
use std::path::PathBuf;

use rtarm_plot::{LinePlot, PlotError, Series};

use super::{CliError, out};

const AFTER_HELP: &str = "\
The CSV: a header row of column names, then one row per sample, fields separated by commas
(no quoting). Only the plotted columns (and the --where column) must hold numbers; an empty
field or nan in them leaves a gap in the line. Each --y column is one series, named by its
column in the legend.
  rtarmd --telemetry FILE.csv: cycle,t,mode,phase,q1..qN,qd1..qN,q_desired1..qN,error1..qN,
                               torque1..qN,latency_us,cycle_us,saturated,complete
  rtarm simulate --csv FILE:   iteration,t,q_d1..qN,q1..qN,tau1..tauN (every iteration's samples
                               one after the other: --where iteration=K picks one)
Labels and the title take any text (quote it in the shell). Bad input exits with code 2.

Examples:
  rtarm simulate --arm config/arms/cmu-ddarm2.toml --scheme ct --trajectory t1 --iterations 2 --csv t1.csv
  rtarm plot t1.csv --x t --y q_d2,q2 --where iteration=2 --out t1.png
  rtarm plot t1.csv --x t --y tau2,tau3 --where iteration=1 --out tau.png --size 640x360
  rtarmd --config config/rtarmd.sim.toml --sim --state-dir /tmp/rtarm --run pick --stop-after-run --telemetry tel.csv
  rtarm plot tel.csv --x t --y error1,error2,error3 --out tel.png";

#[derive(clap::Args)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// The CSV file, header row first.
    #[arg(value_name = "FILE.csv")]
    file: PathBuf,
    /// The column of the x axis.
    #[arg(long, value_name = "COLUMN")]
    x: String,
    /// The columns plotted against it, one series each.
    #[arg(long, value_name = "COL[,COL...]", value_delimiter = ',', required = true)]
    y: Vec<String>,
    /// The PNG file to write.
    #[arg(long, value_name = "FILE.png")]
    out: PathBuf,
    /// Of the --y columns, these drawn dashed (a curve that may lie on
    /// another then shows it through the gaps).
    #[arg(long, value_name = "COL[,COL...]", value_delimiter = ',')]
    dashed: Vec<String>,
    /// Log-scale y axis (values ≤ 0 are left out), e.g. an RMSE against the repetition.
    #[arg(long)]
    log_y: bool,
    /// Title (default: the CSV file's name).
    #[arg(long, value_name = "TEXT")]
    title: Option<String>,
    /// x axis label, with its unit (default: the x column's name).
    #[arg(long, value_name = "TEXT")]
    x_label: Option<String>,
    /// y axis label, with its unit (default: the y columns' names).
    #[arg(long, value_name = "TEXT")]
    y_label: Option<String>,
    /// Only the rows whose COLUMN holds the number VALUE.
    #[arg(long = "where", value_name = "COLUMN=VALUE")]
    filter: Option<String>,
    /// Image size in pixels.
    #[arg(long, value_name = "WxH", default_value = "800x450")]
    size: String,
}

fn bad(msg: String) -> CliError {
    CliError::Input(anyhow::anyhow!(msg))
}

/// "800x450" as (800, 450).
fn size(s: &str) -> Result<(u32, u32), CliError> {
    let parsed = s
        .split_once(['x', '×'])
        .and_then(|(w, h)| Some((w.trim().parse().ok()?, h.trim().parse().ok()?)));
    parsed.ok_or_else(|| {
        bad(format!(
            "--size: expected WIDTHxHEIGHT such as 800x450, found {s:?}"
        ))
    })
}

/// A field as a number: empty or nan is a gap (NaN).
fn number(field: &str) -> Option<f64> {
    if field.is_empty() {
        return Some(f64::NAN);
    }
    field.parse().ok()
}

/// The columns `wanted` of the CSV `text` (from `file`), one vector per
/// column, from the rows that pass `filter` (column, value).
fn read_columns(
    file: &str,
    text: &str,
    wanted: &[&str],
    filter: Option<(&str, f64)>,
) -> Result<Vec<Vec<f64>>, CliError> {
    let mut lines = text.lines().enumerate();
    let Some((_, header)) = lines.next() else {
        return Err(bad(format!(
            "{file}: empty file, expected a header row of column names"
        )));
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let index = |name: &str| {
        names.iter().position(|n| *n == name).ok_or_else(|| {
            bad(format!(
                "{file}: no column {name:?}; its columns are: {}",
                names.join(", ")
            ))
        })
    };
    let columns = wanted.iter().map(|n| index(n)).collect::<Result<Vec<_>, _>>()?;
    let filter = filter.map(|(n, v)| index(n).map(|i| (i, v))).transpose()?;
    let mut values = vec![Vec::new(); wanted.len()];
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let line_no = i + 1;
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(bad(format!(
                "{file}:{line_no}: {} fields, the header has {}",
                fields.len(),
                names.len()
            )));
        }
        let parse = |c: usize| {
            number(fields[c]).ok_or_else(|| {
                bad(format!(
                    "{file}:{line_no}: column {} ({}): {:?} is not a number",
                    c + 1,
                    names[c],
                    fields[c]
                ))
            })
        };
        if let Some((c, v)) = filter
            && parse(c)? != v
        {
            continue;
        }
        for (k, &c) in columns.iter().enumerate() {
            values[k].push(parse(c)?);
        }
    }
    if values[0].is_empty() {
        return Err(bad(match filter {
            Some(_) => format!("{file}: no data row passes --where"),
            None => format!("{file}: no data rows after the header"),
        }));
    }
    Ok(values)
}

/// "COLUMN=VALUE" as (COLUMN, VALUE).
fn filter(s: &str) -> Result<(&str, f64), CliError> {
    let (c, v) = s
        .split_once('=')
        .ok_or_else(|| bad(format!("--where: expected COLUMN=VALUE, found {s:?}")))?;
    let v = v
        .trim()
        .parse()
        .map_err(|_| bad(format!("--where: {v:?} is not a number")))?;
    Ok((c.trim(), v))
}

pub fn run(args: &Args) -> Result<(), CliError> {
    let (width, height) = size(&args.size)?;
    let file = args.file.display().to_string();
    let text = std::fs::read_to_string(&args.file).map_err(|e| bad(format!("cannot read {file}: {e}")))?;
    let mut wanted: Vec<&str> = vec![args.x.as_str()];
    wanted.extend(args.y.iter().map(String::as_str));
    let filter = args.filter.as_deref().map(filter).transpose()?;
    let mut columns = read_columns(&file, &text, &wanted, filter)?;
    let x = columns.remove(0);
    let rows = x.len();
    if args.log_y && !columns.iter().flatten().any(|v| *v > 0.0 && v.is_finite()) {
        return Err(bad(format!(
            "--log-y: no value above 0 in {} of {file}",
            args.y.join(", ")
        )));
    }
    let title = args.title.clone().unwrap_or_else(|| {
        let name = args
            .file
            .file_name()
            .map_or(file.clone(), |n| n.to_string_lossy().into_owned());
        match &args.filter {
            Some(f) => format!("{name} ({f})"),
            None => name,
        }
    });
    let mut plot = LinePlot::new()
        .size(width, height)
        .title(title)
        .x_label(args.x_label.clone().unwrap_or_else(|| args.x.clone()))
        .y_label(args.y_label.clone().unwrap_or_else(|| args.y.join(", ")))
        .log_y(args.log_y);
    if let Some(d) = args.dashed.iter().find(|d| !args.y.contains(d)) {
        return Err(bad(format!(
            "--dashed {d}: not one of the --y columns ({})",
            args.y.join(", ")
        )));
    }
    for (name, y) in args.y.iter().zip(columns) {
        let series = Series::new(name.as_str(), x.clone(), y);
        plot = plot.series(if args.dashed.contains(name) {
            series.dashed()
        } else {
            series
        });
    }
    plot.render(&args.out).map_err(|e| match e {
        PlotError::Size { .. } => bad(format!("--size: {e}")),
        e => CliError::Runtime(anyhow::Error::new(e).context(format!("cannot plot {}", args.out.display()))),
    })?;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "wrote {} ({width} × {height}): {rows} rows of {file}, {} against {}",
        args.out.display(),
        args.y.join(", "),
        args.x
    );
    out(format_args!("{s}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    const CSV: &str = "t,mode,q1\n0,hold,1.5\n0.001,hold,\n0.002,run,2e-3\n";

    #[test]
    fn columns_are_read_by_name_and_empty_fields_are_gaps() {
        let v = read_columns("f.csv", CSV, &["t", "q1"], None).ok().unwrap();
        assert_eq!(v[0], [0.0, 0.001, 0.002]);
        assert_eq!(v[1][0], 1.5);
        assert!(v[1][1].is_nan());
        assert_eq!(v[1][2], 2e-3);
    }

    fn message(r: Result<Vec<Vec<f64>>, CliError>) -> String {
        match r {
            Err(CliError::Input(e)) => e.to_string(),
            Err(CliError::Runtime(e)) => panic!("runtime error {e}"),
            Ok(_) => panic!("accepted"),
        }
    }

    #[test]
    fn a_missing_column_lists_the_columns() {
        let m = message(read_columns("f.csv", CSV, &["t", "q2"], None));
        assert_eq!(m, "f.csv: no column \"q2\"; its columns are: t, mode, q1");
    }

    #[test]
    fn a_bad_number_names_line_and_column() {
        let m = message(read_columns("f.csv", CSV, &["t", "mode"], None));
        assert_eq!(m, "f.csv:2: column 2 (mode): \"hold\" is not a number");
        let m = message(read_columns("f.csv", "t,q1\n0,1\n1\n", &["t"], None));
        assert_eq!(m, "f.csv:3: 1 fields, the header has 2");
    }

    #[test]
    fn where_keeps_the_matching_rows() {
        let csv = "iteration,t,q1\n1,0,5\n1,1,6\n2,0,7\n2,1,8\n";
        let v = read_columns("f.csv", csv, &["t", "q1"], Some(("iteration", 2.0)))
            .ok()
            .unwrap();
        assert_eq!(v[1], [7.0, 8.0]);
        let m = message(read_columns("f.csv", csv, &["t"], Some(("iteration", 3.0))));
        assert!(m.contains("no data row passes --where"), "{m}");
    }

    #[test]
    fn sizes_and_filters_parse() {
        assert_eq!(size("640x360").ok(), Some((640, 360)));
        assert!(size("640").is_err());
        assert_eq!(filter("iteration=2").ok(), Some(("iteration", 2.0)));
        assert!(filter("iteration").is_err());
    }
}
