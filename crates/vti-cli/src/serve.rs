//! `vti serve`: the terrain daemon.

use crate::cli::ServeArgs;
use crate::view;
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
    let dt_s = cfg.dt_s;
    // The undisturbed ground, for the view's sinkage (resolved only when there is a view).
    let ground =
        if args.view.view || args.view.record.is_some() { Some(vti_ground::Ground::resolve(&cfg.terrain)?) } else { None };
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
    if let Some(recorder) = view::Recorder::start(&args.view, "vti-serve", dt_s)? {
        tracing::info!(rate_hz = args.view.view_rate_hz, "view: frames to Rerun on their own thread");
        if let Some(ground) = ground {
            daemon.set_tap(Box::new(view::ViewTap::new(recorder, args.view.view_rate_hz, ground)));
        }
    }
    daemon.run()?;
    // (The recording is closed when the daemon and its tap go.)
    Ok(())
}
