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

/// Chart layout, in pixels: the plotting area is the panel less these.
const MARGIN: u32 = 10;
const Y_LABEL_AREA: u32 = 70;
/// plotters' legend box: 5 px from the plotting area's edge, 10 px inside, 30 px of line sample.
const LEGEND_INSET: u32 = 5;
const LEGEND_PAD: u32 = 10;
const LEGEND_SAMPLE: u32 = 30;

/// Stacked panels sharing the figure width, each on its own y-scale; written through a
/// temporary file.
pub fn panels(path: &Path, panels: &[Panel]) -> Result<(), String> {
    draw(path, panels, None)
}

/// As [`panels`], every panel on one y-scale (the panels' values are to be compared).
pub fn panels_one_y_scale(path: &Path, panels: &[Panel]) -> Result<(), String> {
    let y = range(
        panels
            .iter()
            .flat_map(|p| p.series.iter().flat_map(|s| s.y.iter().copied())),
    );
    draw(path, panels, Some(y))
}

fn draw(path: &Path, panels: &[Panel], y_range: Option<(f64, f64)>) -> Result<(), String> {
    let h = 320 * panels.len() as u32;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let areas = root.split_evenly((panels.len(), 1));
        for (area, p) in areas.iter().zip(panels) {
            let (x0, x1) = range(p.series.iter().flat_map(|s| s.x.iter().copied()));
            // room on the right for the legend box, so that it covers no curve: the data end
            // left of the box by a margin (plotters sizes the box by the same text estimate)
            let font: TextStyle = ("sans-serif", 12).into_font().into();
            let text_w = p
                .series
                .iter()
                .map(|s| area.estimate_text_size(&s.name, &font).map_or(0, |d| d.0))
                .max()
                .unwrap_or(0);
            let plot_w = area
                .dim_in_pixel()
                .0
                .saturating_sub(2 * MARGIN + Y_LABEL_AREA) as f64;
            let box_w = (text_w + LEGEND_SAMPLE + 2 * LEGEND_PAD + LEGEND_INSET) as f64;
            let data_w = (plot_w - box_w - LEGEND_PAD as f64).max(0.5 * plot_w);
            let x1 = x0 + (x1 - x0) * plot_w / data_w;
            let (y0, y1) =
                y_range.unwrap_or_else(|| range(p.series.iter().flat_map(|s| s.y.iter().copied())));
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
                .margin(MARGIN)
                .x_label_area_size(40)
                .y_label_area_size(Y_LABEL_AREA)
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
                .margin(LEGEND_PAD)
                .legend_area_size(LEGEND_SAMPLE)
                .label_font(font.clone())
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

    type Curve = Vec<(f64, f64)>;

    /// (x, y, width, height) of the `<rect>`s with a black border, and the points of the
    /// curves (polylines wider than the axes' 1 px, longer than the legend's two-point samples),
    /// in pixels, panel by panel (top to bottom).
    fn legend_boxes_and_curves(svg: &str) -> (Vec<[f64; 4]>, Vec<Curve>) {
        let attr = |e: &str, a: &str| -> Option<String> {
            let v = &e[e.find(&format!(" {a}=\""))? + a.len() + 3..];
            Some(v[..v.find('"')?].to_string())
        };
        let num = |e: &str, a: &str| attr(e, a).and_then(|v| v.parse::<f64>().ok());
        let boxes = svg
            .split("<rect")
            .skip(1)
            .filter(|e| attr(e, "stroke").as_deref() == Some("#000000"))
            .filter_map(|e| {
                Some([
                    num(e, "x")?,
                    num(e, "y")?,
                    num(e, "width")?,
                    num(e, "height")?,
                ])
            })
            .collect();
        let curves = svg
            .split("<polyline")
            .skip(1)
            .filter(|e| num(e, "stroke-width").is_some_and(|w| w > 1.0))
            .filter_map(|e| {
                let pts = attr(e, "points")?;
                let pts: Vec<(f64, f64)> = pts
                    .split_whitespace()
                    .filter_map(|p| {
                        let (x, y) = p.split_once(',')?;
                        Some((x.parse().ok()?, y.parse().ok()?))
                    })
                    .collect();
                (pts.len() > 2).then_some(pts)
            })
            .collect();
        (boxes, curves)
    }

    #[test]
    fn the_legend_covers_no_curve_however_long_its_labels() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("l.svg");
        let x: Vec<f64> = (1..=20).map(|k| k as f64).collect();
        // curves that end high, under where an upper-right legend sits
        let rising = |a: f64| x.iter().map(|v| a * v).collect::<Vec<f64>>();
        let panel = |names: [&str; 3]| Panel {
            title: "J".into(),
            x_label: "iteration".into(),
            y_label: "J".into(),
            series: names
                .iter()
                .zip([1.0, 0.98, 0.96])
                .map(|(n, a)| Series::new(*n, &x, &rising(a)))
                .collect(),
        };
        panels(
            &p,
            &[
                panel(["a", "b", "c"]),
                panel([
                    "gamma=0.05 tau=100 bsn_m=9 forgetting=0.99",
                    "gamma=0.1 tau=100 bsn_m=9 forgetting=0.99",
                    "C3 = C1 + BSN LFFC (m 9, gamma 0.1)",
                ]),
            ],
        )
        .unwrap();
        let (boxes, curves) = legend_boxes_and_curves(&std::fs::read_to_string(&p).unwrap());
        assert_eq!((boxes.len(), curves.len()), (2, 6), "{boxes:?}");
        for (k, c) in curves.iter().enumerate() {
            let [bx, by, _, bh] = boxes[k / 3];
            for &(x, y) in c {
                assert!(
                    x < bx || y > by + bh,
                    "panel {}: curve point ({x}, {y}) under the legend at x {bx}, y {by}..{}",
                    k / 3,
                    by + bh
                );
            }
        }
    }

    #[test]
    fn one_y_scale_puts_equal_values_at_equal_heights_in_every_panel() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.svg");
        let x: Vec<f64> = (1..=5).map(|k| k as f64).collect();
        let panel = |y: f64| Panel {
            title: "J".into(),
            x_label: "iteration".into(),
            y_label: "J".into(),
            series: vec![
                Series::new("flat", &x, &[y; 5]),
                Series::new("one", &x, &[1.0; 5]),
            ],
        };
        panels_one_y_scale(&p, &[panel(0.5), panel(2.0)]).unwrap();
        let (_, curves) = legend_boxes_and_curves(&std::fs::read_to_string(&p).unwrap());
        // J = 1 sits at the same height within each panel (panel height 320 px)
        let (a, b) = (curves[1][0].1, curves[3][0].1 - 320.0);
        assert!((a - b).abs() < 1.0, "J = 1 at {a} and {b} px");
        // each on its own scale, it does not
        panels(&p, &[panel(0.5), panel(2.0)]).unwrap();
        let (_, curves) = legend_boxes_and_curves(&std::fs::read_to_string(&p).unwrap());
        let (a, b) = (curves[1][0].1, curves[3][0].1 - 320.0);
        assert!((a - b).abs() > 10.0, "J = 1 at {a} and {b} px");
    }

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
