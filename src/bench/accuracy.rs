//! `raycsg bench accuracy`: what each digit of accuracy costs, measured on
//! this machine, as one markdown page with tables and PNG plots.
//!
//! A section is a function from the `quick` flag to a [`Section`]; the page
//! is the machine header, then every section of [`SECTIONS`] in order.
//! Adding a section is one line in that list.

use std::path::Path;
use std::time::Instant;

use crate::bench::report::Section;
use crate::bench::{images, plot, precision, scaling, solver, tolerance, volume};
use crate::error::{Error, Result};

/// What a section is: measured with the tiny workloads when `quick`.
pub type SectionFn = fn(bool) -> Result<Section>;

/// The sections of the page, in order. A section that cannot fail is
/// listed as `|quick| Ok(module::section(quick))`.
pub const SECTIONS: &[SectionFn] = &[
    volume::section,
    images::section,
    solver::section,
    tolerance::section,
    precision::section,
    scaling::section,
];

/// Where the plots go, relative to the page's folder.
pub const PLOT_DIR: &str = "accuracy";

/// Measures every section and returns the page. With `out`, the plots are
/// written as PNGs into `PLOT_DIR` beside it (the page itself is written by
/// the caller); without, the page says where each plot would be.
///
/// # Errors
/// A section that cannot be measured (a missing peer, say), or a plot that
/// cannot be written.
pub fn run(quick: bool, out: Option<&Path>, command: &str) -> Result<String> {
    let start = Instant::now();
    // Before anything is written: the page and its plots are tracked files.
    let commit = commit();
    // The folder first, so that a bad path fails before minutes of measuring.
    let dir = out.map(|o| o.parent().unwrap_or(Path::new("")).join(PLOT_DIR));
    if let Some(d) = &dir {
        std::fs::create_dir_all(d).map_err(|source| Error::Write { path: d.clone(), source })?;
    }
    let mut sections = Vec::new();
    for f in SECTIONS {
        sections.push(f(quick)?);
    }
    let mut files = std::collections::HashSet::new();
    for p in sections.iter().flat_map(|s| &s.plots) {
        if p.file.is_empty() || !p.file.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
            return Err(Error::Usage(format!(
                "a plot's file stem must be letters, digits, - or _: `{}`",
                p.file
            )));
        }
        if !files.insert(p.file.clone()) {
            return Err(Error::Usage(format!("two plots are named `{}`", p.file)));
        }
    }
    if let Some(d) = &dir {
        for p in sections.iter().flat_map(|s| &s.plots) {
            plot::write_png(p, &d.join(format!("{}.png", p.file)))?;
        }
    }
    Ok(page(&sections, quick, command, commit.as_deref(), start.elapsed().as_secs_f64(), dir.is_some()))
}

/// The page: header, contents, sections.
fn page(
    sections: &[Section],
    quick: bool,
    command: &str,
    commit: Option<&str>,
    seconds: f64,
    plots_written: bool,
) -> String {
    let mut t = String::from("# Accuracy and what it costs\n\n");
    t += "How much accuracy each approach gives for its time, measured on one machine by one run of\n\
          `raycsg bench accuracy`. Every number below was measured by that run; nothing is copied in.\n\
          The machine is shared and has two cores, so timings are noisy: what is compared was measured\n\
          side by side in the same run, and ratios mean more than absolute seconds.\n\n";
    if quick {
        t += "**This is a `--quick` run: tiny workloads that check the command works, not measurements to quote.**\n\n";
    }
    t += &machine(command, commit, seconds);
    t += "\n## Contents\n\n";
    for (i, s) in sections.iter().enumerate() {
        t += &format!("{}. [{}](#{})\n", i + 1, s.title, anchor(&format!("{} {}", i + 1, s.title)));
    }
    for (i, s) in sections.iter().enumerate() {
        t += &format!("\n## {} {}\n\n", i + 1, s.title);
        t += s.text.trim_end();
        t += "\n";
        for p in &s.plots {
            if plots_written {
                t += &format!("\n![{}]({PLOT_DIR}/{}.png)\n", p.title, p.file);
            } else {
                t += &format!("\n(plot: {}, written as {PLOT_DIR}/{}.png with --out)\n", p.title, p.file);
            }
        }
    }
    t
}

/// GitHub's anchor for a heading: lower case, spaces to `-`, punctuation dropped.
fn anchor(heading: &str) -> String {
    heading
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// The header: machine, date, version, command.
fn machine(command: &str, commit: Option<&str>, seconds: f64) -> String {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let cpu = super::cpu_name().unwrap_or_else(|| "unknown".into());

    let mut t = String::from("| | |\n|---|---|\n");
    t += &format!(
        "| machine | {cpu}, {cores} cores available, {} {} |\n",
        std::env::consts::OS,
        std::env::consts::ARCH
    );
    t += &format!("| date | {} UTC |\n", utc_now());
    t += &format!(
        "| raycsg | {}{} (release build) |\n",
        env!("CARGO_PKG_VERSION"),
        commit.map_or_else(String::new, |c| format!(", commit {c}"))
    );
    t += &format!("| command | `{command}` |\n");
    t += &format!("| run time | {seconds:.0} s for the whole page |\n");
    t
}

/// The commit the program runs in (`git describe`), if it runs in a work tree.
fn commit() -> Option<String> {
    std::process::Command::new("git")
        .args(["describe", "--always", "--dirty", "--abbrev=12"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
        .filter(|s| !s.is_empty())
}

/// The current time as `YYYY-MM-DD HH:MM`, from the system clock.
fn utc_now() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Days to a civil date (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02} {:02}:{:02}", rem / 3600, rem % 3600 / 60)
}

/// Tells standard error how far the measurement has got (the full run
/// takes minutes).
pub fn progress(what: &str) {
    eprintln!("bench accuracy: {what}");
}

/// A markdown table.
#[must_use]
pub fn table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut t = format!(
        "| {} |\n|{}|\n",
        header.join(" | "),
        header.iter().map(|_| "---").collect::<Vec<_>>().join("|")
    );
    for r in rows {
        t += &format!("| {} |\n", r.join(" | "));
    }
    t
}

/// A number with `sig` significant digits, in scientific notation when
/// very large or small.
#[must_use]
pub fn sig(x: f64, sig: usize) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() {
        return format!("{x}");
    }
    let e = x.abs().log10().floor() as i32;
    if (-3..5).contains(&e) {
        let decimals = (sig as i32 - 1 - e).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.prec$e}", prec = sig.saturating_sub(1))
    }
}

/// Seconds in a readable unit.
#[must_use]
pub fn secs(s: f64) -> String {
    if s >= 1.0 {
        format!("{s:.2} s")
    } else if s >= 1e-3 {
        format!("{:.2} ms", s * 1e3)
    } else {
        format!("{:.1} µs", s * 1e6)
    }
}

/// The least-squares line `y = a + b x` through the points: `(a, b)`, or
/// `None` with fewer than two distinct x.
#[must_use]
pub fn fit(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let (mx, my) = (points.iter().map(|p| p.0).sum::<f64>() / n, points.iter().map(|p| p.1).sum::<f64>() / n);
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if !(sxx > 0.0) {
        return None;
    }
    let b = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / sxx;
    Some((my - b * mx, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn helpers() {
        assert_eq!(anchor("1 Volume: kernel & mesh"), "1-volume-kernel--mesh");
        let (a, b) = fit(&[(0.0, 1.0), (1.0, 3.0), (2.0, 5.0)]).expect("a line");
        assert!((a - 1.0).abs() < 1e-12 && (b - 2.0).abs() < 1e-12);
        assert_eq!(fit(&[(1.0, 1.0)]), None);
        assert_eq!(sig(0.012345, 3), "0.0123");
        assert_eq!(sig(1.5e-9, 2), "1.5e-9");
        assert!(table(&["a", "b"], &[vec!["1".into(), "2".into()]]).contains("| 1 | 2 |"));
        assert_eq!(utc_now().len(), 16);
    }
}
