//! `shaketrack report DIR [DIR ...] [--out DIR]`.

use std::path::{Path, PathBuf};

use shaketrack::pipeline::output::check_out;
use shaketrack::report::{render_comparison, render_validation};

/// Runs `report`: one folder re-renders its own report; several folders give the cross-test
/// report in `out`.
/// `force` lets `out` replace an earlier shaketrack output.
pub fn report(dirs: &[PathBuf], out: Option<&Path>, force: bool) -> anyhow::Result<()> {
    if let Some(out) = out {
        let inputs: Vec<&Path> = dirs.iter().map(PathBuf::as_path).collect();
        check_out(out, &inputs, force)?;
    }
    let pb = super::progress_bar(dirs.len(), "report");
    let page = match dirs {
        [] => anyhow::bail!("report: give at least one scored folder"),
        [one] if out.is_none() => {
            let p = render_validation(one)?;
            pb.inc(1);
            p
        }
        many => {
            let Some(out) = out else {
                anyhow::bail!("report: several folders need --out DIR for the cross-test report")
            };
            for d in many {
                // Each folder must be a scored folder; re-render its own page too.
                render_validation(d)?;
                pb.inc(1);
            }
            render_comparison(many, out)?
        }
    };
    pb.finish_and_clear();
    println!("report: {}", page.display());
    Ok(())
}
