//! `vti serve`: the terrain daemon.

use crate::cli::ServeArgs;
use anyhow::{Context, Result};
use iceoryx2::prelude::ipc;
use vti_server::{Daemon, ServerConfig};

/// Runs the daemon until SIGINT/SIGTERM.
pub fn run(args: &ServeArgs) -> Result<()> {
    if args.print_default_config {
        let text = toml::to_string(&ServerConfig::default()).context("serialising the defaults")?;
        println!("{text}");
        return Ok(());
    }
    let mut cfg = match &args.config {
        Some(path) => ServerConfig::load(path)?,
        None => {
            tracing::info!("no --config: running on the built-in defaults (config/default.toml)");
            ServerConfig::default()
        }
    };
    if let Some(i) = &args.instance {
        cfg.instance = i.clone();
    }
    cfg.validate()?;
    let mut daemon = match &args.resume {
        None => Daemon::<ipc::Service>::new(cfg)?,
        Some(p) => {
            let path = if p.as_os_str() == "latest" {
                vti_server::snapshot::checkpoint_path(&cfg.snapshot_dir, &cfg.instance)
            } else {
                p.clone()
            };
            if !path.exists() {
                anyhow::bail!(
                    "--resume {}: no such file (checkpoints are written every checkpoint_every_s to snapshot_dir)",
                    path.display()
                );
            }
            Daemon::<ipc::Service>::resume(cfg, &path)?
        }
    };
    daemon.run()?;
    Ok(())
}
