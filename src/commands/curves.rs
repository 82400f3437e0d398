//! `fusenav curves`: `curves.png` of a run or model folder.

use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct CurvesArgs {
    dir: PathBuf,
}

pub fn run(args: CurvesArgs) -> anyhow::Result<()> {
    let history = fusenav_train::log::read_metrics(&args.dir)?;
    fusenav_train::log::write_curves(&args.dir, &history)?;
    println!("wrote {}", args.dir.join("curves.png").display());
    Ok(())
}
