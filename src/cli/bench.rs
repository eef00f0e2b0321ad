//! `tcfcal bench`: the accuracy and cycle-time benchmark on the virtual cell (Monte Carlo over
//! random tool faults), as a table or JSON; the table gives each estimator's TCP error RMS
//! beside its ratio to the paper's midpoint form.

use super::Failure;
use crate::sim::Scenario;
use crate::workflow::bench::{ScenarioBench, bench_scenario};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario to benchmark (repeatable); all built-in scenarios when absent
    #[arg(long = "scenario")]
    scenarios: Vec<String>,
    /// Runs per scenario, each with a new random fault (1 to 100000)
    #[arg(long, default_value_t = 200)]
    runs: usize,
    /// Seed of the cells and faults
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print JSON (an array, one object per scenario) instead of a table
    #[arg(long)]
    json: bool,
}

/// The most runs per scenario: a benchmark of this size takes hours already.
const MAX_RUNS: usize = 100_000;

pub fn run(args: &Args) -> Result<(), Failure> {
    if !(1..=MAX_RUNS).contains(&args.runs) {
        return Err(Failure::BadInput(format!(
            "--runs {}: a benchmark needs 1 to {MAX_RUNS} runs per scenario (its figures are statistics of the runs)",
            args.runs
        )));
    }
    let names: Vec<String> = if args.scenarios.is_empty() {
        Scenario::builtin_names()
            .iter()
            .map(|s| s.to_string())
            .collect()
    } else {
        args.scenarios.clone()
    };
    let mut scenarios = Vec::new();
    for name in &names {
        scenarios.push(Scenario::load(name).map_err(|e| Failure::BadInput(e.to_string()))?);
    }
    let mut results = Vec::new();
    for scenario in scenarios {
        let name = scenario.name.clone();
        let runs = args.runs;
        let result = bench_scenario(scenario, runs, args.seed, |done| {
            if !args.json && (done % 20 == 0 || done == runs) {
                eprint!("\r{name}: {done}/{runs} runs");
            }
        })
        .map_err(|e| Failure::Procedure(format!("{name}: {e}")))?;
        if !args.json {
            eprintln!();
        }
        results.push(result);
    }
    if args.json {
        let text = serde_json::to_string_pretty(&results)
            .map_err(|e| Failure::Procedure(e.to_string()))?;
        super::print_out(&format!("{text}\n"));
    } else {
        super::print_out(&table(&results));
    }
    Ok(())
}

fn table(results: &[ScenarioBench]) -> String {
    // "÷ paper": the estimator's TCP error RMS over the paper's midpoint form's, same runs.
    let mut out = String::from(
        "scenario        estimator       TCP RMS mm  ÷ paper  p95 mm  max mm  axis RMS °  max °  repeat. mm  solve µs  full s (med/max)  check s (med/max)\n",
    );
    for r in results {
        let paper_rms = r.estimators.paper_midpoint.tcp_error_mm.rms;
        for (name, e) in [
            ("pose LSQ", &r.estimators.pose_lsq),
            ("timing", &r.estimators.timing),
            ("paper midpoint", &r.estimators.paper_midpoint),
        ] {
            out += &format!(
                "{:<15} {:<14} {:>11.4} {:>8.2} {:>7.4} {:>7.4} {:>11.4} {:>6.3} {:>11.4} {:>9.0}  {:>6.2} / {:<6.2}    {:>6.2} / {:<6.2}\n",
                r.scenario,
                name,
                e.tcp_error_mm.rms,
                e.tcp_error_mm.rms / paper_rms,
                e.tcp_error_mm.p95,
                e.tcp_error_mm.max,
                e.axis_error_deg.rms,
                e.axis_error_deg.max,
                e.repeatability_mm,
                e.solve_us.median,
                r.cycle_time_s.full.median,
                r.cycle_time_s.full.max,
                r.cycle_time_s.check.median,
                r.cycle_time_s.check.max,
            );
        }
        for (kind, parts) in [
            ("full", &r.time_breakdown_s.full),
            ("check", &r.time_breakdown_s.check),
        ] {
            let listed: Vec<String> = parts
                .iter()
                .map(|(name, s)| format!("{name} {s:.3}"))
                .collect();
            out += &format!("{:<15} {kind} s per run: {}\n", "", listed.join(", "));
        }
        for (name, e) in [
            ("pose LSQ", &r.estimators.pose_lsq),
            ("timing", &r.estimators.timing),
        ] {
            let m = e.mean_error_mm;
            out += &format!(
                "{:<15} {name} error: across the axis {:.4} mm RMS, along {:.4}; mean (flange x, y, z) {:.4}, {:.4}, {:.4} mm\n",
                "", e.across_axis_rms_mm, e.along_axis_rms_mm, m[0], m[1], m[2]
            );
        }
        if let Some(c) = &r.estimators.pose_lsq.coverage {
            let (m, b, s) = (&c.median_ratio, &c.beyond_2_5_sigma, &c.median_sigma);
            out += &format!(
                "{:<15} pose LSQ σ over {} runs: median |error|/σ x {:.2} y {:.2} z {:.2} position {:.2} direction {:.2}; beyond 2.5 σ x {:.1} % y {:.1} % z {:.1} % position {:.1} % direction {:.1} %; median σ x {:.4} y {:.4} z {:.4} mm, direction {:.4}°\n",
                "",
                c.runs,
                m.x,
                m.y,
                m.z,
                m.position,
                m.direction,
                100.0 * b.x,
                100.0 * b.y,
                100.0 * b.z,
                100.0 * b.position,
                100.0 * b.direction,
                s.x,
                s.y,
                s.z,
                s.direction
            );
        }
        let o = &r.outcomes;
        out += &format!(
            "{:<15} {} runs: {} within 0.1 mm, {} failed with a reason, {} wrong\n",
            "", r.runs, o.within_0_1_mm, o.failed, o.wrong
        );
        for (reason, n) in &o.failure_reasons {
            out += &format!("{:<15}   {n} × {reason}\n", "");
        }
    }
    out
}
