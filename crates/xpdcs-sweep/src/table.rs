//! The sweep's tables: a CSV for tools and a Markdown table for people. Neither holds a
//! wall time, so equal sweeps write equal bytes.

use std::fmt::Write as _;

use crate::grid::Grid;
use crate::runner::CellOutcome;

/// One row per cell: its coordinates, then per joint L2 (eq. 11 as printed), RMS, max |e|
/// and the RMS of the run's second half, late commands, modeled slack, the trajectory
/// fingerprint, and the cell's outcome (`completed`, `safe-stop`, `deadlock`, or without
/// numbers `diverged`, `interrupted`, `failed`) with its message.
pub fn csv(grid: &Grid, results: &[CellOutcome]) -> String {
    let mut s = String::from("cell,law,omega,topology,variant,duration_s");
    for j in &grid.joint_names {
        let _ = write!(s, ",{j}_l2_paper,{j}_rms,{j}_max_abs,{j}_rms_settled");
    }
    s.push_str(",late_commands,slack_s,trajectory_fnv1a,outcome,message\n");
    for (i, (cell, result)) in grid.cells.iter().zip(results).enumerate() {
        let _ = write!(
            s,
            "{i},{},{},{},{},{}",
            cell.law_name(),
            cell.omega.map_or(String::new(), |w| w.to_string()),
            field(&cell.topology),
            field(&cell.variant.clone().unwrap_or_default()),
            cell.duration_s
        );
        let r = match result {
            Ok(r) => r,
            Err(failure) => {
                let empty = ",".repeat(4 * grid.joint_names.len() + 3);
                let _ = writeln!(
                    s,
                    "{empty},{},{}",
                    failure.outcome.as_str(),
                    quoted(&failure.message)
                );
                continue;
            }
        };
        for (j, settled) in r.summary.joints.iter().zip(&r.settled_rms) {
            let _ = write!(
                s,
                ",{:e},{:e},{:e},{:e}",
                j.l2_paper, j.rms, j.max_abs, settled
            );
        }
        // The static model has no slack for a cycle that deadlocks: an empty field.
        let slack = r
            .summary
            .slack_s
            .map_or(String::new(), |v| format!("{v:e}"));
        let _ = writeln!(
            s,
            ",{},{slack},{},{},",
            r.summary.late_commands,
            r.summary.trajectory_fnv1a,
            r.summary.outcome.as_str()
        );
    }
    s
}

/// A name as a CSV field: as it is, or quoted if it holds a comma, a quote or a line break.
fn field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        quoted(text)
    } else {
        text.to_string()
    }
}

/// A CSV field in quotes, its quotes doubled (RFC 4180); line breaks become spaces.
fn quoted(text: &str) -> String {
    format!(
        "\"{}\"",
        text.replace('"', "\"\"").replace(['\n', '\r'], " ")
    )
}

/// The same cells as a Markdown table, the paper's link 0 and link 1 first.
pub fn markdown(grid: &Grid, results: &[CellOutcome]) -> String {
    let first = [grid.link0, grid.link1];
    let mut order: Vec<usize> = first.to_vec();
    order.dedup();
    order.extend((0..grid.joint_names.len()).filter(|j| !first.contains(j)));
    let paper = |j: usize| {
        if j == grid.link0 {
            " (link 0)"
        } else if j == grid.link1 {
            " (link 1)"
        } else {
            ""
        }
    };
    let mut s = format!(
        "Tracking error per cell of `{}`, in rad: L2 is eq. 11 as printed, (1/t)(integral e^2 dt)^(1/2); RMS and max |e| over the whole run; settled is the RMS of its second half.\n\n| law | omega (rad/s) | topology | variant | t (s) |",
        grid.source.display()
    );
    for &j in &order {
        let _ = write!(
            s,
            " {}{} L2 | RMS | max | settled |",
            grid.joint_names[j],
            paper(j)
        );
    }
    s.push_str(" late |\n|---|---|---|---|---|");
    s.push_str(&"---|---|---|---|".repeat(order.len()));
    s.push_str("---|\n");
    for (cell, result) in grid.cells.iter().zip(results) {
        let _ = write!(
            s,
            "| {} | {} | {} | {} | {} |",
            cell.law_name(),
            cell.omega.map_or("-".into(), |w| w.to_string()),
            cell.topology,
            cell.variant.clone().unwrap_or("-".into()),
            cell.duration_s
        );
        match result {
            Ok(r) => {
                for &j in &order {
                    let e = &r.summary.joints[j];
                    let _ = write!(
                        s,
                        " {:.3e} | {:.3e} | {:.3e} | {:.3e} |",
                        e.l2_paper, e.rms, e.max_abs, r.settled_rms[j]
                    );
                }
                let _ = writeln!(s, " {} |", r.summary.late_commands);
            }
            Err(e) => {
                let _ = writeln!(
                    s,
                    " {}: {} |",
                    e.outcome.as_str(),
                    e.message.replace('|', "/")
                );
            }
        }
    }
    s
}
