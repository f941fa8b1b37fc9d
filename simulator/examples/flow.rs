//! Runs the `flow` command until the CLI has it:
//! `cargo run --release -p kinogram-sim --example flow -- A.png B.png [OUT.flo] [--bench N]`.

use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut bench = None;
    if let Some(i) = args.iter().position(|a| a == "--bench") {
        bench = Some(args.get(i + 1).map_or(Ok(100), |n| n.parse())?);
        args.drain(i..(i + 2).min(args.len()));
    }
    let mut out = None;
    if let Some(i) = args.iter().position(|a| a == "--out") {
        out = args.get(i + 1).map(PathBuf::from);
        args.drain(i..(i + 2).min(args.len()));
    }
    let [a, b] = <[String; 2]>::try_from(args)
        .map_err(|_| anyhow::anyhow!("usage: flow A.png B.png [--out F.flo] [--bench N]"))?;
    let report =
        kinogram_sim::flowcmd::flow_command(a.as_ref(), b.as_ref(), out.as_deref(), bench)?;
    print!("{report}");
    Ok(())
}
