//! `vti ground`: the undisturbed ground a config builds — base surface, roads, detail — drawn
//! as a shaded relief map, to see before serving it that a road sits where it should.

use crate::cli::GroundArgs;
use crate::plot::{err, register_font};
use anyhow::{bail, Context, Result};
use plotters::prelude::*;
use vti_server::ServerConfig;

/// Most cells a side of the map draws (larger terrains are sampled every k-th column).
const MAX_DRAWN: usize = 400;

/// Height colour: green lowlands through tan to brown and white peaks, t in [0, 1].
fn relief(t: f64) -> (f64, f64, f64) {
    let stops = [
        (0.0, (0.16, 0.42, 0.20)),
        (0.35, (0.55, 0.66, 0.32)),
        (0.65, (0.78, 0.67, 0.45)),
        (0.9, (0.55, 0.40, 0.28)),
        (1.0, (0.95, 0.95, 0.95)),
    ];
    let t = t.clamp(0.0, 1.0);
    let k = stops.windows(2).position(|w| t <= w[1].0).unwrap_or(stops.len() - 2);
    let ((t0, a), (t1, b)) = (stops[k], stops[k + 1]);
    let f = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
    (a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1), a.2 + f * (b.2 - a.2))
}

/// Lambert shade of a surface with slopes (dz/dx, dz/dy) under light from the north-west,
/// 45° up, in [0.35, 1].
fn shade(dzdx: f64, dzdy: f64) -> f64 {
    let n = vti_terrain::terrain::normal_from_slopes(dzdx, dzdy);
    let l = [-0.5, 0.5, std::f64::consts::FRAC_1_SQRT_2];
    (0.35 + 0.65 * (n[0] * l[0] + n[1] * l[1] + n[2] * l[2]).max(0.0) / 0.93).min(1.0)
}

pub fn run(args: &GroundArgs) -> Result<()> {
    let cfg = match &args.config {
        Some(path) => ServerConfig::load(path)?,
        None => ServerConfig::default(),
    };
    if cfg.terrain.tiles.is_some() {
        bail!("`vti ground` draws untiled terrains; this config's world is tiled (`[terrain.tiles]`)");
    }
    let t = vti_ground::terrain(cfg.terrain.clone()).context("building the terrain")?;
    let [nx, ny] = t.size();
    let z = &t.columns.undisturbed_m;
    let (lo, hi) = z.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let s = t.spacing();
    let (x0, y0) = (cfg.terrain.origin_m[0], cfg.terrain.origin_m[1]);
    let (w, h) = (nx as f64 * s, ny as f64 * s);
    println!("ground: {nx} × {ny} columns of {s} m, x {x0:.3} … {:.3} m, y {y0:.3} … {:.3} m", x0 + w, y0 + h);
    println!("undisturbed height {lo:.4} … {hi:.4} m ({:.1} mm of relief)", (hi - lo) * 1e3);
    for (k, r) in cfg.terrain.roads.iter().enumerate() {
        println!("road {k}: {}", r.path.display());
    }
    register_font();
    let step = nx.max(ny).div_ceil(MAX_DRAWN);
    // The map 720 px along its longer side, the other in proportion (at least 160 px).
    let px = |cells: usize| ((720 * cells / nx.max(ny)) as u32).max(160);
    let (mw, mh) = (px(nx) + 70, px(ny) + 80);
    let root = BitMapBackend::new(&args.out, (mw + 120, mh)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (map, bar) = root.split_horizontally(mw);
    let title =
        args.config.as_ref().and_then(|p| p.file_name()).map_or("built-in defaults".into(), |n| n.to_string_lossy().to_string());
    let mut c = ChartBuilder::on(&map)
        .caption(format!("{title}: undisturbed ground, {lo:.3} … {hi:.3} m"), ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(50)
        .build_cartesian_2d(x0..x0 + w, y0..y0 + h)
        .map_err(err)?;
    c.configure_mesh().x_desc("x (m)").y_desc("y (m)").disable_mesh().draw().map_err(err)?;
    let (is, js) = ((0..nx).step_by(step), (0..ny).step_by(step));
    let cells: Vec<(usize, usize)> = js.flat_map(|j| is.clone().map(move |i| (i, j))).collect();
    let span = (hi - lo).max(1e-9);
    c.draw_series(cells.iter().map(|&(i, j)| {
        let (x, y) = t.column_centre(i, j);
        let at = |i: usize, j: usize| z[t.column_index(i.min(nx - 1), j.min(ny - 1))];
        let dzdx = (at(i + 1, j) - at(i.saturating_sub(1), j)) / (2.0 * s);
        let dzdy = (at(i, j + 1) - at(i, j.saturating_sub(1))) / (2.0 * s);
        let (r, g, b) = relief((at(i, j) - lo) / span);
        let k = shade(dzdx, dzdy);
        let half = step as f64 * s / 2.0;
        let colour = RGBColor((r * k * 255.0) as u8, (g * k * 255.0) as u8, (b * k * 255.0) as u8);
        Rectangle::new([(x - s / 2.0, y - s / 2.0), (x - s / 2.0 + 2.0 * half, y - s / 2.0 + 2.0 * half)], colour.filled())
    }))
    .map_err(err)?;
    // The colour bar.
    let mut b = ChartBuilder::on(&bar)
        .margin_top(34)
        .margin_bottom(40)
        .margin_right(50)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..1.0, lo..lo + span)
        .map_err(err)?;
    b.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc("z (m)")
        .y_label_formatter(&|v| format!("{v:.2}"))
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(err)?;
    b.draw_series((0..100).map(|k| {
        let (r, g, bl) = relief(k as f64 / 99.0);
        let (a, e) = (lo + span * k as f64 / 100.0, lo + span * (k + 1) as f64 / 100.0);
        Rectangle::new([(0.0, a), (1.0, e)], RGBColor((r * 255.0) as u8, (g * 255.0) as u8, (bl * 255.0) as u8).filled())
    }))
    .map_err(err)?;
    root.present().map_err(err)?;
    println!("wrote {}", args.out.display());
    Ok(())
}
