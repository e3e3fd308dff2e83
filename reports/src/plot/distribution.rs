//! Distributions over trials: strip plots per category with their medians, histograms.

use plotters::prelude::*;

use super::{FONT, Figure, HEIGHT, WIDTH, finite_range, padded, plot_err};
use crate::ReportError;
use crate::colour::{self, MEASURED};

/// Values per category as dots, one row per category, with the median as a bar.
pub fn strip_plot(
    name: &str,
    caption: &str,
    x_desc: &str,
    groups: &[(String, Vec<f64>)],
) -> Result<Figure, ReportError> {
    let Some(xr) = finite_range(groups.iter().flat_map(|g| g.1.iter().copied())) else {
        return Ok(Figure::note(name, caption, "No finite values."));
    };
    let (x0, x1) = padded(xr, 0.05);
    let n = groups.len();
    let height = 90 + 46 * n as u32;
    let err = plot_err(name);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let mut chart = ChartBuilder::on(&root)
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(130)
            .build_cartesian_2d(x0..x1, -0.5..(n as f64 - 0.5))
            .map_err(&err)?;
        let names = |v: &f64| {
            let k = v.round();
            if (v - k).abs() > 1e-9 || k < 0.0 {
                return String::new();
            }
            groups
                .get(k as usize)
                .map_or(String::new(), |g| g.0.clone())
        };
        chart
            .configure_mesh()
            .disable_y_mesh()
            .light_line_style(RGBColor(0xee, 0xee, 0xee))
            .bold_line_style(RGBColor(0xdd, 0xdd, 0xdd))
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .x_desc(x_desc)
            .y_labels(n.max(1) * 2 + 1)
            .y_label_formatter(&names)
            .draw()
            .map_err(&err)?;
        for (k, (_, values)) in groups.iter().enumerate() {
            let c = colour::category(k);
            let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
            // Deterministic jitter (golden-ratio sequence) so overlapping trials separate.
            chart
                .draw_series(finite.iter().enumerate().map(|(i, &v)| {
                    let jitter = ((i as f64 * 0.618_033_988_75).fract() - 0.5) * 0.5;
                    Circle::new((v, k as f64 + jitter), 4, c.mix(0.75).filled())
                }))
                .map_err(&err)?;
            if let Some(m) = median(&finite) {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(m, k as f64 - 0.38), (m, k as f64 + 0.38)],
                        ShapeStyle::from(MEASURED).stroke_width(2),
                    )))
                    .map_err(&err)?;
            }
        }
        root.present().map_err(&err)?;
    }
    Ok(Figure::drawn(name, caption, svg))
}

/// Median of finite values.
pub fn median(values: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Counts of finite values in equal bins (about sqrt(n), 5 to 30).
pub fn histogram(
    name: &str,
    caption: &str,
    x_desc: &str,
    values: &[f64],
) -> Result<Figure, ReportError> {
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let Some(range) = finite_range(finite.iter().copied()) else {
        return Ok(Figure::note(name, caption, "No finite values."));
    };
    let (lo, hi) = padded(range, 0.02);
    let bins = ((finite.len() as f64).sqrt().ceil() as usize).clamp(5, 30);
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0u32; bins];
    for v in &finite {
        counts[(((v - lo) / width) as usize).min(bins - 1)] += 1;
    }
    let top = f64::from(counts.iter().copied().max().unwrap_or(1)) * 1.1;
    let err = plot_err(name);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let mut chart = ChartBuilder::on(&root)
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(78)
            .build_cartesian_2d(lo..hi, 0.0..top)
            .map_err(&err)?;
        let int_fmt = |v: &f64| {
            if (v - v.round()).abs() < 1e-9 {
                format!("{}", v.round() as i64)
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .light_line_style(RGBColor(0xee, 0xee, 0xee))
            .bold_line_style(RGBColor(0xdd, 0xdd, 0xdd))
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .x_desc(x_desc)
            .y_desc("trials")
            .y_label_formatter(&int_fmt)
            .draw()
            .map_err(&err)?;
        chart
            .draw_series(
                counts
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| **c > 0)
                    .map(|(i, &c)| {
                        let a = lo + width * i as f64;
                        Rectangle::new(
                            [(a, 0.0), (a + width, f64::from(c))],
                            colour::category(0).filled(),
                        )
                    }),
            )
            .map_err(&err)?;
        root.present().map_err(&err)?;
    }
    Ok(Figure::drawn(name, caption, svg))
}

#[cfg(test)]
mod tests {
    use super::*;

    // Guards the median of an even count.
    #[test]
    fn median_even() {
        assert_eq!(median(&[4.0, 1.0, f64::NAN, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[f64::NAN]), None);
    }
}
