//! Outputs of `vti run`: VTK files for ParaView and the paper's figures as PNG.

use crate::plot::err;
use crate::run::{RunResult, Scenario};
use anyhow::Result;
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::Path;
use vti_client::ContactPoint;
use vti_terrain::Terrain;

/// Vertical displacement (down, m) of the centre of element k of column c: the column stands on
/// a fixed base, so it is the thickness lost below the centre.
pub fn element_displacement(t: &Terrain, c: usize, k: usize) -> f64 {
    let nz = t.layers();
    let h0 = t.grid().layer_thickness_m;
    let base = c * nz;
    let below: f64 = (k + 1..nz).map(|j| h0 - t.elements.thickness_m[base + j] as f64).sum();
    below + 0.5 * (h0 - t.elements.thickness_m[base + k] as f64)
}

/// Legacy-VTK surface (heights, sinkage, column energy) and volume (density, vertical
/// displacement, energy density) files.
pub fn write_vtk(dir: &Path, t: &Terrain, step: u64) -> Result<()> {
    let [nx, ny] = t.size();
    let nz = t.layers();
    let mut s = format!("# vtk DataFile Version 3.0\nVTI surface, tick {step}\nASCII\nDATASET STRUCTURED_GRID\nDIMENSIONS {nx} {ny} 1\nPOINTS {} double\n", nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            let (x, y) = t.column_centre(i, j);
            writeln!(s, "{x} {y} {}", t.columns.height_m[t.column_index(i, j)])?;
        }
    }
    writeln!(s, "POINT_DATA {}", nx * ny)?;
    type Field<'a> = (&'static str, &'a dyn Fn(usize) -> f64);
    let fields: [Field<'_>; 3] = [
        ("height_m", &|c: usize| t.columns.height_m[c]),
        ("sinkage_m", &|c: usize| t.columns.undisturbed_m[c] - t.columns.height_m[c]),
        ("energy_j", &|c: usize| t.columns.energy_j[c]),
    ];
    for (name, f) in fields {
        writeln!(s, "SCALARS {name} double 1\nLOOKUP_TABLE default")?;
        for c in 0..nx * ny {
            writeln!(s, "{}", f(c))?;
        }
    }
    std::fs::write(dir.join(format!("surface_{step:06}.vtk")), s)?;
    let n = nx * ny * nz;
    let mut v = format!("# vtk DataFile Version 3.0\nVTI soil volume, tick {step}\nASCII\nDATASET STRUCTURED_GRID\nDIMENSIONS {nx} {ny} {nz}\nPOINTS {n} double\n");
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let (x, y) = t.column_centre(i, j);
                let c = t.column_index(i, j);
                writeln!(v, "{x} {y} {}", t.columns.undisturbed_m[c] - t.layer_depth(k) - element_displacement(t, c, k))?;
            }
        }
    }
    writeln!(v, "POINT_DATA {n}")?;
    let area = t.spacing() * t.spacing();
    for name in ["density_kg_m3", "vertical_displacement_m", "energy_density_j_m3"] {
        writeln!(v, "SCALARS {name} double 1\nLOOKUP_TABLE default")?;
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let c = t.column_index(i, j);
                    let e = c * nz + k;
                    let val = match name {
                        "density_kg_m3" => t.elements.rho_kg_m3[e] as f64,
                        "vertical_displacement_m" => element_displacement(t, c, k),
                        _ => t.elements.energy_j[e] as f64 / (area * t.grid().layer_thickness_m),
                    };
                    writeln!(v, "{val}")?;
                }
            }
        }
    }
    std::fs::write(dir.join(format!("volume_{step:06}.vtk")), v)?;
    Ok(())
}

/// A field value's colour between `lo` and `hi`: white → yellow → red → dark red.
pub fn colour(v: f64, lo: f64, hi: f64) -> RGBColor {
    let t = if hi > lo { ((v - lo) / (hi - lo)).clamp(0.0, 1.0) } else { 0.0 };
    // White → yellow → red → dark red.
    let (r, g, b) = if t < 0.5 { (1.0, 1.0, 1.0 - 2.0 * t) } else { (1.0 - 0.5 * (t - 0.5), 2.0 * (1.0 - t), 0.0) };
    RGBColor((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8)
}

/// A field on the x–depth slice under the path (row j of columns), as a coloured grid.
fn slice_figure(path: &Path, title: &str, unit: &str, t: &Terrain, j: usize, value: &dyn Fn(usize, usize) -> f64) -> Result<()> {
    crate::plot::register_font();
    let [nx, _] = t.size();
    let nz = t.layers();
    let s = t.spacing();
    let (x0, _) = t.column_centre(0, j);
    let depth = nz as f64 * t.grid().layer_thickness_m;
    let vals: Vec<f64> =
        (0..nx).flat_map(|i| (0..nz).map(move |k| (i, k))).map(|(i, k)| value(t.column_index(i, j), k)).collect();
    let hi = vals.iter().cloned().fold(0.0f64, f64::max).max(1e-12);
    let root = BitMapBackend::new(path, (1200, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut c = ChartBuilder::on(&root)
        .caption(format!("{title} (max {hi:.3e} {unit})"), ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(x0 - s / 2.0..x0 + (nx as f64 - 0.5) * s, -depth..0.0)
        .map_err(err)?;
    c.configure_mesh().x_desc("x (m)").y_desc("depth below the undisturbed surface (m)").disable_mesh().draw().map_err(err)?;
    let h = t.grid().layer_thickness_m;
    c.draw_series((0..nx).flat_map(|i| (0..nz).map(move |k| (i, k))).map(|(i, k)| {
        let x = x0 + i as f64 * s;
        let z = -(k as f64) * h;
        Rectangle::new([(x - s / 2.0, z - h), (x + s / 2.0, z)], colour(vals[i * nz + k], 0.0, hi).filled())
    }))
    .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// Writes the VTK files and the figures (like the paper's Figs. 6–11).
pub fn write_all(dir: &Path, sc: &Scenario, r: &RunResult) -> Result<()> {
    let t = &r.terrain;
    write_vtk(dir, t, t.tick)?;
    crate::plot::register_font();
    let ny = t.size()[1];
    // The row of columns under the path.
    let (_, y0) = t.column_centre(0, 0);
    let j = (((sc.start_m[1] - y0) / t.spacing()).round().max(0.0) as usize).min(ny - 1);
    surface_figure(dir, sc, t, j)?;
    forces_figure(dir, sc, &r.final_contacts)?;
    energy_figure(dir, sc, r)?;
    // Fig. 9: vertical displacement field; Fig. 11: deformation energy density field.
    slice_figure(
        &dir.join("fig9_displacement.png"),
        &format!("{}: total vertical displacement under the path", sc.name),
        "m",
        t,
        j,
        &|c, k| element_displacement(t, c, k),
    )?;
    let vol = t.spacing() * t.spacing() * t.grid().layer_thickness_m;
    let nz = t.layers();
    slice_figure(
        &dir.join("fig11_energy.png"),
        &format!("{}: total deformation energy density under the path", sc.name),
        "J/m³",
        t,
        j,
        &|c, k| (t.elements.energy_j[c * nz + k] as f64 / vol).max(0.0),
    )?;
    Ok(())
}

/// Fig. 6: the undeformed and the deformed surface along row `j` (the path).
fn surface_figure(dir: &Path, sc: &Scenario, t: &Terrain, j: usize) -> Result<()> {
    let nx = t.size()[0];
    let path = dir.join("fig6_surface.png");
    let root = BitMapBackend::new(&path, (1200, 450)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let pts: Vec<(f64, f64, f64)> = (0..nx)
        .map(|i| {
            let c = t.column_index(i, j);
            (t.column_centre(i, j).0, t.columns.undisturbed_m[c], t.columns.height_m[c])
        })
        .collect();
    let lo = pts.iter().map(|p| p.2).fold(f64::INFINITY, f64::min);
    let hi = pts.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    let pad = ((hi - lo) * 0.1).max(1e-3);
    let mut c = ChartBuilder::on(&root)
        .caption(format!("{}: surface along the path (y = {:.3} m)", sc.name, sc.start_m[1]), ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(pts[0].0..pts[nx - 1].0, lo - pad..hi + pad)
        .map_err(err)?;
    c.configure_mesh().x_desc("x (m)").y_desc("height (m)").draw().map_err(err)?;
    c.draw_series(LineSeries::new(pts.iter().map(|p| (p.0, p.1)), BLACK.stroke_width(1)))
        .map_err(err)?
        .label("undeformed")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], BLACK));
    c.draw_series(LineSeries::new(pts.iter().map(|p| (p.0, p.2)), RED.stroke_width(2)))
        .map_err(err)?
        .label("deformed")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], RED));
    c.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// Figs. 7/10: the tire–terrain force vectors at the final step (x–z plane), force on the soil.
fn forces_figure(dir: &Path, sc: &Scenario, cs: &[ContactPoint]) -> Result<()> {
    let path = dir.join("fig7_forces.png");
    let root = BitMapBackend::new(&path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let fmax = cs.iter().map(|c| ((c.force_n[0] as f64).powi(2) + (c.force_n[2] as f64).powi(2)).sqrt()).fold(1e-9, f64::max);
    let (xlo, xhi) =
        cs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), c| (a.min(c.position_m[0]), b.max(c.position_m[0])));
    let (zlo, zhi) =
        cs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), c| (a.min(c.position_m[2]), b.max(c.position_m[2])));
    let (xlo, xhi, zlo, zhi) = if cs.is_empty() { (0.0, 1.0, 0.0, 1.0) } else { (xlo - 0.1, xhi + 0.1, zlo - 0.1, zhi + 0.05) };
    let scale = 0.08 / fmax;
    let mut c = ChartBuilder::on(&root)
        .caption(
            format!("{}: force on the soil at the last step ({} points, max {:.1} N)", sc.name, cs.len(), fmax),
            ("sans-serif", 16),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(xlo..xhi, zlo..zhi)
        .map_err(err)?;
    c.configure_mesh().x_desc("x (m)").y_desc("z (m)").draw().map_err(err)?;
    c.draw_series(cs.iter().map(|p| {
        let (x, z) = (p.position_m[0], p.position_m[2]);
        PathElement::new([(x, z), (x + p.force_n[0] as f64 * scale, z + p.force_n[2] as f64 * scale)], BLUE.stroke_width(1))
    }))
    .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// Fig. 8: the energy per step and cumulative.
fn energy_figure(dir: &Path, sc: &Scenario, r: &RunResult) -> Result<()> {
    let path = dir.join("fig8_energy.png");
    let root = BitMapBackend::new(&path, (1000, 450)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let tmax = r.rows.last().map_or(1.0, |x| x.time_s);
    let emax = r.rows.iter().map(|x| x.energy_total_j).fold(1e-9, f64::max);
    let smax = r.rows.iter().map(|x| x.energy_step_j.abs()).fold(1e-9, f64::max);
    let mut c = ChartBuilder::on(&root)
        .caption(format!("{}: soil deformation energy", sc.name), ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .right_y_label_area_size(60)
        .build_cartesian_2d(0.0..tmax, 0.0..emax * 1.05)
        .map_err(err)?
        .set_secondary_coord(0.0..tmax, -smax * 0.1..smax * 1.05);
    c.configure_mesh().x_desc("time (s)").y_desc("cumulative energy (J)").draw().map_err(err)?;
    c.configure_secondary_axes().y_desc("energy per step (J)").draw().map_err(err)?;
    c.draw_series(LineSeries::new(r.rows.iter().map(|x| (x.time_s, x.energy_total_j)), RED.stroke_width(2)))
        .map_err(err)?
        .label("cumulative")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], RED));
    c.draw_secondary_series(LineSeries::new(r.rows.iter().map(|x| (x.time_s, x.energy_step_j)), BLUE.stroke_width(1)))
        .map_err(err)?
        .label("per step")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], BLUE));
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}
