//! Line plots for the report, as SVG.
//!
//! plotters with only its SVG backend: SVG text is drawn by the viewer, so no font file or
//! system font library is needed (plotters' bitmap backend would need a TrueType font, either
//! from the system through font-kit or one we ship). SVG renders in browsers and in GitHub's
//! Markdown view of `report.md`.

use std::path::Path;

use plotters::prelude::*;

pub struct Series {
    pub name: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
}

impl Series {
    pub fn new(name: impl Into<String>, x: &[f64], y: &[f64]) -> Series {
        Series {
            name: name.into(),
            x: x.to_vec(),
            y: y.to_vec(),
        }
    }
}

pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

const COLORS: [RGBColor; 6] = [
    RGBColor(0, 0, 0),
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
];

/// Series a panel can show in distinct colours.
pub const PALETTE_SIZE: usize = COLORS.len();

fn range(it: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = it
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6 * hi.abs().max(1.0));
    (lo - pad, hi + pad)
}

/// Stacked panels sharing the figure width; written through a temporary file.
pub fn panels(path: &Path, panels: &[Panel]) -> Result<(), String> {
    let h = 320 * panels.len() as u32;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let areas = root.split_evenly((panels.len(), 1));
        for (area, p) in areas.iter().zip(panels) {
            let (x0, x1) = range(p.series.iter().flat_map(|s| s.x.iter().copied()));
            // room on the right for the legend, so that it does not cover the curves' ends
            let x1 = x1 + 0.25 * (x1 - x0);
            let (y0, y1) = range(p.series.iter().flat_map(|s| s.y.iter().copied()));
            // iterations and other counts: integer ticks only, without a `.0`
            let counts = p
                .series
                .iter()
                .all(|s| s.x.iter().all(|x| x.fract() == 0.0));
            let tick = move |v: &f64| {
                if !counts {
                    format!("{v}")
                } else if v.fract() == 0.0 {
                    format!("{v:.0}")
                } else {
                    String::new()
                }
            };
            let mut chart = ChartBuilder::on(area)
                .caption(&p.title, ("sans-serif", 18))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(70)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc(&p.x_label)
                .y_desc(&p.y_label)
                .x_label_formatter(&tick)
                .draw()
                .map_err(|e| e.to_string())?;
            let n = p.series.len();
            for (k, s) in p.series.iter().enumerate() {
                let color = COLORS[k % COLORS.len()];
                // earlier series wider: one that agrees with a later one still shows around it
                let width = 2 + 2 * (n - 1 - k).min(3) as u32;
                chart
                    .draw_series(LineSeries::new(
                        s.x.iter().zip(&s.y).map(|(x, y)| (*x, *y)),
                        color.stroke_width(width),
                    ))
                    .map_err(|e| e.to_string())?
                    .label(&s.name)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    crate::cosim::util::write_atomic(path, svg.as_bytes()).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_an_svg_with_every_series_and_label() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.svg");
        let x: Vec<f64> = (0..50).map(|k| k as f64).collect();
        let y: Vec<f64> = x.iter().map(|v| v.sin()).collect();
        panels(
            &p,
            &[
                Panel {
                    title: "first".into(),
                    x_label: "t (s)".into(),
                    y_label: "y".into(),
                    series: vec![
                        Series::new("sine", &x, &y),
                        Series::new("flat", &x, &vec![0.5; 50]),
                    ],
                },
                Panel {
                    title: "second".into(),
                    x_label: "t (s)".into(),
                    y_label: "z".into(),
                    series: vec![Series::new("only", &x, &x)],
                },
            ],
        )
        .unwrap();
        let s = std::fs::read_to_string(&p).unwrap();
        assert!(s.starts_with("<svg"));
        for w in ["first", "second", "sine", "flat", "only", "t (s)"] {
            assert!(s.contains(w), "{w} missing");
        }
        assert!(s.matches("<polyline").count() >= 3);
    }

    #[test]
    fn equal_series_both_show_and_count_axes_have_integer_ticks() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("j.svg");
        let x: Vec<f64> = (1..=10).map(|k| k as f64).collect();
        let y: Vec<f64> = x.iter().map(|v| 1.0 / v).collect();
        panels(
            &p,
            &[Panel {
                title: "J".into(),
                x_label: "iteration".into(),
                y_label: "J".into(),
                series: vec![Series::new("C3", &x, &y), Series::new("C4", &x, &y)],
            }],
        )
        .unwrap();
        let s = std::fs::read_to_string(&p).unwrap();
        // the first-drawn of two equal curves is wider, so it is not hidden under the second
        // the curves are the polylines wider than the axes' 1 px, in drawing order
        let widths: Vec<u32> = s
            .split("<polyline")
            .skip(1)
            .filter_map(|p| {
                let v = &p[p.find("stroke-width=\"")? + 14..];
                v[..v.find('"')?].parse().ok()
            })
            .filter(|w| *w > 1)
            .collect();
        assert!(widths.len() >= 2 && widths[0] > widths[1], "{widths:?}");
        assert!(
            !s.contains(">\n2.0\n<") && !s.contains(">2.0<"),
            "a `.0` tick"
        );
        assert!(
            s.contains(">\n2\n<") || s.contains(">2<"),
            "no integer tick"
        );
    }
}
