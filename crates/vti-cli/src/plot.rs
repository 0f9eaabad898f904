//! PNG figures (plotters, bitmap backend, with the bundled DejaVu Sans so no system font
//! library is needed).

use crate::plate::ProfileRow;
use anyhow::{anyhow, Result};
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is compiled in; failing to parse it is a build defect.
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .unwrap_or_else(|_| panic!("bundled font is invalid"));
    });
}

/// A plotters error as an anyhow error.
pub fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("drawing the figure failed: {e:?}")
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(v), h.max(v)));
    if !lo.is_finite() || !hi.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9 * hi.abs().max(1.0));
    (lo - pad, hi + pad)
}

/// The plate test figure: stress profile, density profile, and the sinkage history.
pub fn plate_figure(
    path: &Path,
    soil: &str,
    radius_m: f64,
    pressure_pa: f64,
    nu: f64,
    profile: &[ProfileRow],
    closed_form: &[(f64, f64)],
    history: &[(f64, f64, f64, f64)],
) -> Result<()> {
    register_font();
    let root = BitMapBackend::new(path, (1500, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let title = format!("vti plate: {soil}, a = {radius_m} m, q = {:.0} kPa, ν = {nu}", pressure_pa / 1e3);
    let root = root.titled(&title, ("sans-serif", 22)).map_err(err)?;
    let panels = root.split_evenly((1, 3));
    let depth_max = profile.last().map_or(1.0, |r| r.depth_m * 1.02);

    // Stress vs depth (depth downwards).
    let smax = profile.iter().map(|r| r.sigma_z_pa.max(r.p_pa)).fold(pressure_pa, f64::max) / 1e3 * 1.05;
    let mut c = ChartBuilder::on(&panels[0])
        .caption("stress under the centre at peak load", ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..smax, depth_max..0.0)
        .map_err(err)?;
    c.configure_mesh().x_desc("stress (kPa)").y_desc("depth (m)").draw().map_err(err)?;
    c.draw_series(LineSeries::new(closed_form.iter().map(|&(z, s)| (s / 1e3, z)), BLACK.stroke_width(1)))
        .map_err(err)?
        .label("q(1 − c^ν) closed form")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], BLACK));
    c.draw_series(profile.iter().map(|r| Circle::new((r.sigma_z_pa / 1e3, r.depth_m), 3, BLUE.filled())))
        .map_err(err)?
        .label("σ_z (terrain step)")
        .legend(|(x, y)| Circle::new((x + 9, y), 3, BLUE.filled()));
    c.draw_series(LineSeries::new(profile.iter().map(|r| (r.p_pa / 1e3, r.depth_m)), RED.stroke_width(2)))
        .map_err(err)?
        .label("p = tr σ / 3")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], RED));
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(err)?;

    // Density vs depth.
    let (dlo, dhi) = range(profile.iter().flat_map(|r| [r.density_initial, r.density_peak, r.density_final]));
    let mut c = ChartBuilder::on(&panels[1])
        .caption("bulk density under the centre", ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(dlo..dhi, depth_max..0.0)
        .map_err(err)?;
    c.configure_mesh().x_desc("density (kg/m³)").y_desc("depth (m)").draw().map_err(err)?;
    for (name, color, f) in [
        ("initial", BLACK, (|r: &ProfileRow| r.density_initial) as fn(&ProfileRow) -> f64),
        ("at peak load", RED, |r: &ProfileRow| r.density_peak),
        ("after release", BLUE, |r: &ProfileRow| r.density_final),
    ] {
        c.draw_series(LineSeries::new(profile.iter().map(|r| (f(r), r.depth_m)), color.stroke_width(2)))
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], color));
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(err)?;

    // Sinkage and pressure vs time.
    let tmax = history.last().map_or(1.0, |h| h.0.max(1e-9));
    let smax = history.iter().map(|h| h.2.max(h.3)).fold(0.0, f64::max).max(1e-9) * 1e3 * 1.1;
    let mut c = ChartBuilder::on(&panels[2])
        .caption("sinkage and plate pressure", ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .right_y_label_area_size(55)
        .build_cartesian_2d(0.0..tmax, 0.0..smax)
        .map_err(err)?
        .set_secondary_coord(0.0..tmax, 0.0..pressure_pa / 1e3 * 1.1);
    c.configure_mesh().x_desc("time (s)").y_desc("sinkage (mm)").draw().map_err(err)?;
    c.configure_secondary_axes().y_desc("pressure (kPa)").draw().map_err(err)?;
    c.draw_series(LineSeries::new(history.iter().map(|h| (h.0, h.2 * 1e3)), BLUE.stroke_width(2)))
        .map_err(err)?
        .label("sinkage, centre")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], BLUE));
    c.draw_series(LineSeries::new(history.iter().map(|h| (h.0, h.3 * 1e3)), BLUE.mix(0.5).stroke_width(1)))
        .map_err(err)?
        .label("sinkage, mean under plate")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], BLUE.mix(0.5)));
    c.draw_secondary_series(LineSeries::new(history.iter().map(|h| (h.0, h.1 / 1e3)), RED.stroke_width(1)))
        .map_err(err)?
        .label("pressure")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], RED));
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// The scaling study (like the paper's Figures 4 and 5): time per tick against
/// elements × contacts, log–log, one line per backend.
pub fn scaling_figure(path: &Path, machine: &str, points: &[(String, f64, f64)]) -> Result<()> {
    register_font();
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (xlo, xhi) = range(points.iter().map(|p| p.1.log10()));
    let (ylo, yhi) = range(points.iter().map(|p| p.2.max(1e-4).log10()));
    let mut c = ChartBuilder::on(&root)
        .caption(format!("WS: soil step per tick vs workload — {machine}"), ("sans-serif", 18))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d((10f64.powf(xlo)..10f64.powf(xhi)).log_scale(), (10f64.powf(ylo)..10f64.powf(yhi)).log_scale())
        .map_err(err)?;
    c.configure_mesh().x_desc("soil elements × contact forces").y_desc("ms per tick (median)").draw().map_err(err)?;
    let mut names: Vec<&str> = points.iter().map(|p| p.0.as_str()).collect();
    names.dedup();
    names.sort();
    names.dedup();
    for (k, name) in names.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        let mut pts: Vec<(f64, f64)> = points.iter().filter(|p| p.0 == *name).map(|p| (p.1, p.2.max(1e-4))).collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        c.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
            .map_err(err)?
            .label(name.to_string())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], color));
        c.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled()))).map_err(err)?;
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}
