//! A small figure model (stacked panels of line and marker series) rendered to PNG and SVG
//! with plotters, plus its CSV.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    Line,
    Markers,
    LineMarkers,
}

#[derive(Debug, Clone)]
pub struct Series {
    pub name: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub style: Style,
    /// 0 = test (measured), 1 = theory (predicted), as the paper colours them.
    pub colour: usize,
}

#[derive(Debug, Clone)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Plot log10(y) (non-positive values dropped): PSDs and RMS across points span decades.
    pub log_y: bool,
    /// Names for x = 0, 1, 2 ... (points of a plan): the axis is labelled with them, not as
    /// a number line. Empty for a numeric x.
    pub x_categories: Vec<String>,
    pub series: Vec<Series>,
}

#[derive(Debug, Clone)]
pub struct Figure {
    pub stem: String,
    pub title: String,
    pub panels: Vec<Panel>,
}

// The first two are the paper's test/theory pair; studies with more series (six modes,
// four gust shapes) use the rest.
const COLOURS: [RGBColor; 7] = [
    RGBColor(200, 30, 30),
    RGBColor(20, 70, 200),
    RGBColor(20, 150, 60),
    RGBColor(120, 120, 120),
    RGBColor(230, 140, 0),
    RGBColor(140, 40, 170),
    RGBColor(0, 160, 170),
];

const WIDTH: u32 = 1000;
const PANEL_HEIGHT: u32 = 240;
/// The legend's column right of each panel's plot: a legend inside covers the data (the
/// last point of every panel, where the sweep and the highest frequency sit).
const LEGEND_WIDTH: u32 = 150;

impl Figure {
    /// Writes `<stem>.png` and `<stem>.svg` into `dir`.
    pub fn render(&self, dir: &Path) -> Result<(), crate::ReportError> {
        let size = (WIDTH, PANEL_HEIGHT * self.panels.len().max(1) as u32 + 40);
        let png = dir.join(format!("{}.png", self.stem));
        let svg = dir.join(format!("{}.svg", self.stem));
        draw(BitMapBackend::new(&png, size).into_drawing_area(), self)
            .map_err(|message| drawing(&png, message))?;
        draw(SVGBackend::new(&svg, size).into_drawing_area(), self)
            .map_err(|message| drawing(&svg, message))?;
        Ok(())
    }
}

fn drawing(path: &Path, message: String) -> crate::ReportError {
    crate::ReportError::Draw {
        path: path.to_path_buf(),
        message,
    }
}

fn finite_points(s: &Series, log_y: bool) -> Vec<(f64, f64)> {
    s.x.iter()
        .zip(&s.y)
        .filter(|(x, y)| x.is_finite() && y.is_finite() && (!log_y || **y > 0.0))
        .map(|(x, y)| (*x, if log_y { y.log10() } else { *y }))
        .collect()
}

/// An axis label: plain decimals with as many places as the step between labels needs
/// (0.25, 1.80, 120) while the axis's magnitude `scale` reads well so; engineering notation
/// beyond, with the exponent (a multiple of three) of the axis, so one axis reads in one
/// form (250e-6, 300e-6; 3.20e6).
fn tick_label(v: f64, step: f64, scale: f64) -> String {
    if !v.is_finite() {
        return String::new();
    }
    let step = step.abs();
    let scale = scale.abs().max(v.abs());
    // The axis steps by 1, 2 or 5 times a power of ten near `step`: its places.
    let places_for = |step: f64| -> usize {
        if !(step > 0.0 && step.is_finite()) {
            return 2;
        }
        let decade = 10f64.powf(step.log10().floor());
        let nice = [5.0, 2.0, 1.0]
            .into_iter()
            .map(|m| m * decade)
            .find(|n| *n <= step * (1.0 + 1e-9))
            .unwrap_or(decade);
        (-(nice.log10().floor())).clamp(0.0, 6.0) as usize
    };
    let zero = |s: String| {
        if s.trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            "0".to_string()
        } else {
            s
        }
    };
    if scale == 0.0 || (1e-3..1e5).contains(&scale) {
        let places = places_for(step);
        return zero(format!("{v:.places$}"));
    }
    let exp = (scale.log10().floor() / 3.0).floor() as i32 * 3;
    let m = v / 10f64.powi(exp);
    let places = if step > 0.0 {
        places_for(step / 10f64.powi(exp))
    } else {
        2usize.saturating_sub(m.abs().log10().floor().max(0.0) as usize)
    };
    let s = zero(format!("{m:.places$}"));
    if s == "0" { s } else { format!("{s}e{exp}") }
}

/// Units an axis may carry with an SI prefix (a root displacement in µm, a twist in mrad);
/// accelerations and spectral densities keep their unit and read in engineering notation.
const PREFIXABLE: [&str; 5] = ["m", "rad", "s", "N", "Pa"];

/// The axis label with its unit prefixed for an axis of magnitude `scale`, and the divisor
/// of its values: "RMS [m]" at 4e-4 reads "RMS [µm]", 250, 300. Unchanged (divisor 1) where
/// plain decimals read well (0.1 to 1e4) or the unit takes no prefix.
fn si_axis(label: &str, scale: f64) -> (String, f64) {
    let unchanged = (label.to_string(), 1.0);
    let Some((head, unit)) = label.strip_suffix(']').and_then(|l| l.rsplit_once('[')) else {
        return unchanged;
    };
    let plain = (0.1..1e4).contains(&scale);
    if plain || !(PREFIXABLE.contains(&unit) && scale > 0.0 && scale.is_finite()) {
        return unchanged;
    }
    let exp = ((scale.log10().floor() / 3.0).floor() as i32 * 3).clamp(-9, 6);
    let prefix = match exp {
        -9 => "n",
        -6 => "µ",
        -3 => "m",
        3 => "k",
        6 => "M",
        _ => return unchanged,
    };
    (format!("{head}[{prefix}{unit}]"), 10f64.powi(exp))
}

/// A non-empty range covering `v`, padded so flat data still gets an axis.
fn range(v: impl Iterator<Item = f64>, pad_frac: f64) -> (f64, f64) {
    let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    if !lo.is_finite() || !hi.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    let pad = if span > 0.0 {
        span * pad_frac
    } else {
        lo.abs().max(1e-12) * 0.1
    };
    (lo - pad, hi + pad)
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, fig: &Figure) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let root = root.titled(&fig.title, ("sans-serif", 22)).map_err(e)?;
    let areas = root.split_evenly((fig.panels.len().max(1), 1));
    for (area, panel) in areas.iter().zip(&fig.panels) {
        let pts: Vec<Vec<(f64, f64)>> = panel
            .series
            .iter()
            .map(|s| finite_points(s, panel.log_y))
            .collect();
        let (x0, x1) = if panel.x_categories.is_empty() {
            range(pts.iter().flatten().map(|p| p.0), 0.02)
        } else {
            (-0.5, panel.x_categories.len() as f64 - 0.5)
        };
        let (y0, y1) = range(pts.iter().flatten().map(|p| p.1), 0.08);
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 15))
            .margin(6)
            .margin_right(LEGEND_WIDTH)
            .x_label_area_size(32)
            .y_label_area_size(72)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(e)?;
        // About ten labels per axis: decimals from the step between them.
        let step = (y1 - y0) / 10.0;
        let x_step = (x1 - x0) / 10.0;
        // Log axes: a label's places from the value step to the next label (d (10^step - 1)),
        // so an axis under a decade reads 1.3, 1.6, 2.0 rather than 1, 2, 2.
        let (y_scale, x_scale) = (y0.abs().max(y1.abs()), x0.abs().max(x1.abs()));
        // The axis's largest value sets the form (plain or one exponent) for all its labels.
        let log_top = 10f64.powf(y0.max(y1));
        let (y_desc, div) = si_axis(&panel.y_label, if panel.log_y { log_top } else { y_scale });
        let log_fmt = |v: &f64| {
            let d = 10f64.powf(*v) / div;
            tick_label(d, d * (10f64.powf(step) - 1.0), log_top / div)
        };
        let lin_fmt = |v: &f64| tick_label(*v / div, step / div, y_scale / div);
        let cats = &panel.x_categories;
        let x_fmt = |v: &f64| {
            if cats.is_empty() {
                return tick_label(*v, x_step, x_scale);
            }
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 {
                cats.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        };
        let y_fmt: &dyn Fn(&f64) -> String = if panel.log_y { &log_fmt } else { &lin_fmt };
        // A zero has no place on a log axis (a static point's predicted RMS is 0): it is drawn
        // as an open triangle on the axis floor, and the axis says so, instead of vanishing.
        let zeros: Vec<Vec<f64>> = panel
            .series
            .iter()
            .map(|s| {
                if !panel.log_y {
                    return Vec::new();
                }
                s.x.iter()
                    .zip(&s.y)
                    .filter(|(x, y)| x.is_finite() && **y <= 0.0)
                    .map(|(x, _)| *x)
                    .collect()
            })
            .collect();
        let x_desc = if zeros.iter().any(|z| !z.is_empty()) {
            format!(
                "{} (open triangle on the floor: 0, off a log axis)",
                panel.x_label
            )
        } else {
            panel.x_label.clone()
        };
        chart
            .configure_mesh()
            .x_desc(x_desc.as_str())
            .y_desc(y_desc.as_str())
            .y_label_formatter(y_fmt)
            .x_label_formatter(&x_fmt)
            .x_labels(if cats.is_empty() {
                10
            } else {
                2 * cats.len() + 1
            })
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(e)?;
        for (s, p) in panel.series.iter().zip(pts) {
            let c = COLOURS[s.colour % COLOURS.len()];
            if matches!(s.style, Style::Line | Style::LineMarkers) {
                chart
                    .draw_series(LineSeries::new(p.iter().copied(), c.stroke_width(2)))
                    .map_err(e)?;
            }
            if matches!(s.style, Style::Markers | Style::LineMarkers) {
                chart
                    .draw_series(p.iter().map(|&q| Circle::new(q, 4, c.filled())))
                    .map_err(e)?;
            }
        }
        for (s, z) in panel.series.iter().zip(&zeros) {
            let c = COLOURS[s.colour % COLOURS.len()];
            chart
                .draw_series(
                    z.iter()
                        .map(|&x| TriangleMarker::new((x, y0), 6, c.stroke_width(2))),
                )
                .map_err(e)?;
        }
        // The legend in its own column, outside the plot.
        let (w, _) = area.dim_in_pixel();
        let x = w as i32 - LEGEND_WIDTH as i32 + 4;
        for (i, s) in panel.series.iter().enumerate() {
            let c = COLOURS[s.colour % COLOURS.len()];
            let y = 34 + 16 * i as i32;
            if matches!(s.style, Style::Line | Style::LineMarkers) {
                area.draw(&PathElement::new(
                    vec![(x, y), (x + 18, y)],
                    c.stroke_width(2),
                ))
                .map_err(e)?;
            }
            if matches!(s.style, Style::Markers | Style::LineMarkers) {
                area.draw(&Circle::new((x + 9, y), 4, c.filled()))
                    .map_err(e)?;
            }
            area.draw(&Text::new(
                s.name.as_str(),
                (x + 24, y - 6),
                ("sans-serif", 12),
            ))
            .map_err(e)?;
        }
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Wide CSV for figures whose series share one x per panel: `x, <panel>/<series>...` in rows
/// of the longest series (shorter ones are left empty).
pub fn wide_csv(fig: &Figure, x_name: &str) -> String {
    let cols: Vec<(&Panel, &Series)> = fig
        .panels
        .iter()
        .flat_map(|p| p.series.iter().map(move |s| (p, s)))
        .collect();
    let mut out = String::from(x_name);
    for (p, s) in &cols {
        out.push_str(&format!(
            ",{} {}",
            p.title.split(' ').next().unwrap_or(""),
            s.name
        ));
    }
    out.push('\n');
    let rows = cols.iter().map(|(_, s)| s.x.len()).max().unwrap_or(0);
    let x_of = cols.iter().max_by_key(|(_, s)| s.x.len());
    for i in 0..rows {
        let x = x_of
            .and_then(|(_, s)| s.x.get(i))
            .copied()
            .unwrap_or(f64::NAN);
        out.push_str(&format!("{x}"));
        for (_, s) in &cols {
            match s.y.get(i) {
                Some(v) => out.push_str(&format!(",{v:e}")),
                None => out.push(','),
            }
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (x, text) of every `<text>` element of an SVG written by plotters.
    fn texts(svg: &str) -> Vec<(f64, String)> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| {
                let x = t.split("x=\"").nth(1)?.split('"').next()?.parse().ok()?;
                let body = t.split_once('>')?.1.split("</text>").next()?.trim();
                Some((x, body.to_string()))
            })
            .collect()
    }

    #[test]
    fn the_svg_has_its_legend_outside_the_plot_and_its_axes_labelled() {
        let dir = std::env::temp_dir().join(format!("gustrig-fig-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let x: Vec<f64> = (0..5).map(f64::from).collect();
        let fig = Figure {
            stem: "t".into(),
            title: "structure".into(),
            panels: vec![Panel {
                title: "root_displacement_m RMS".into(),
                x_label: "point".into(),
                y_label: "RMS [m]".into(),
                log_y: false,
                x_categories: Vec::new(),
                series: vec![
                    Series {
                        name: "test".into(),
                        x: x.clone(),
                        y: vec![1e-4, 2e-4, 3e-4, 2e-4, 4e-4],
                        style: Style::Markers,
                        colour: 0,
                    },
                    Series {
                        name: "theory".into(),
                        x,
                        y: vec![1.1e-4, 2.1e-4, 2.9e-4, 2.2e-4, 4.1e-4],
                        style: Style::LineMarkers,
                        colour: 1,
                    },
                ],
            }],
        };
        fig.render(&dir).expect("render");
        let svg = std::fs::read_to_string(dir.join("t.svg")).expect("svg");
        let plot_right = f64::from(WIDTH - LEGEND_WIDTH);
        let t = texts(&svg);
        for name in ["test", "theory"] {
            let (lx, _) = t
                .iter()
                .find(|(_, b)| b == name)
                .unwrap_or_else(|| panic!("legend entry {name}"));
            assert!(*lx > plot_right, "{name} at x = {lx}, inside the plot");
        }
        assert!(t.iter().any(|(_, b)| b == "point"));
        // Metres at 1e-4 read in µm: labels like 250, none like 2.500e-4 or 250e-6.
        assert!(t.iter().any(|(_, b)| b == "RMS [µm]"), "{t:?}");
        assert!(t.iter().any(|(_, b)| b == "250"), "{t:?}");
        assert!(!t.iter().any(|(_, b)| b.contains("e-")), "{t:?}");
        // Ten data markers inside the plot, two legend markers beside it.
        let cx: Vec<f64> = svg
            .split("<circle cx=\"")
            .skip(1)
            .filter_map(|c| c.split('"').next()?.parse().ok())
            .collect();
        assert_eq!(cx.iter().filter(|x| **x < plot_right).count(), 10);
        assert_eq!(cx.iter().filter(|x| **x > plot_right).count(), 2);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Every trace stays inside its own panel, whatever its values: a spike a thousand times
    /// the rest, a NaN gap and infinities (dropped), on linear and log axes alike.
    #[test]
    fn traces_stay_inside_their_panels() {
        let dir = std::env::temp_dir().join(format!("gustrig-figc-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let x: Vec<f64> = (0..200).map(|i| f64::from(i) * 0.01).collect();
        let y = |k: f64| -> Vec<f64> {
            x.iter()
                .enumerate()
                .map(|(i, t)| match i {
                    50 => 1e3 * k,
                    60 => f64::NAN,
                    70 => f64::INFINITY,
                    80 => f64::NEG_INFINITY,
                    _ => k * (1.0 + (10.0 * t).sin() * 0.5),
                })
                .collect()
        };
        let panel = |i: usize, log_y: bool| Panel {
            title: format!("panel {i}"),
            x_label: "time [s]".into(),
            y_label: "a [m/s²]".into(),
            log_y,
            x_categories: Vec::new(),
            series: vec![Series {
                name: format!("trace {i}"),
                x: x.clone(),
                y: y(10f64.powi(i as i32)),
                style: Style::Line,
                colour: i,
            }],
        };
        let fig = Figure {
            stem: "c".into(),
            title: "clipping".into(),
            panels: vec![panel(0, false), panel(1, true), panel(2, false)],
        };
        fig.render(&dir).expect("render");
        let svg = std::fs::read_to_string(dir.join("c.svg")).expect("svg");
        let lines: Vec<&str> = svg.split("<polyline").skip(1).collect();
        for (i, c) in COLOURS.iter().take(3).enumerate() {
            let stroke = format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2);
            let ys: Vec<f64> = lines
                .iter()
                .filter(|l| l.contains(&stroke))
                .filter_map(|l| l.split("points=\"").nth(1)?.split('"').next())
                .flat_map(|pts| pts.split_whitespace())
                .filter_map(|p| p.split(',').nth(1)?.parse().ok())
                .collect();
            assert!(!ys.is_empty(), "panel {i}: no trace drawn ({stroke})");
            // Panel i's band below the figure's title: 40 px + PANEL_HEIGHT each.
            let (top, bottom) = (
                f64::from(PANEL_HEIGHT) * i as f64,
                40.0 + f64::from(PANEL_HEIGHT) * (i + 1) as f64,
            );
            for y in &ys {
                assert!(
                    (top..=bottom).contains(y),
                    "panel {i}: a trace point at y = {y} outside {top}..{bottom}"
                );
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_zero_on_a_log_axis_is_drawn_on_the_floor_and_named() {
        let dir = std::env::temp_dir().join(format!("gustrig-fig0-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let fig = Figure {
            stem: "z".into(),
            title: "zeros".into(),
            panels: vec![Panel {
                title: "tip RMS".into(),
                x_label: "point".into(),
                y_label: "RMS [m/s²]".into(),
                log_y: true,
                x_categories: Vec::new(),
                series: vec![Series {
                    name: "theory".into(),
                    x: vec![0.0, 1.0, 2.0],
                    y: vec![0.0, 0.5, 3.0],
                    style: Style::Markers,
                    colour: 1,
                }],
            }],
        };
        fig.render(&dir).expect("render");
        let svg = std::fs::read_to_string(dir.join("z.svg")).expect("svg");
        let t = texts(&svg);
        assert!(
            t.iter()
                .any(|(_, b)| b.contains("open triangle on the floor: 0")),
            "{t:?}"
        );
        // Two drawable points as circles (and one in the legend), the zero as a triangle.
        assert_eq!(svg.matches("<circle").count(), 3, "{svg}");
        assert!(
            svg.contains("<polygon") || svg.contains("<polyline"),
            "{svg}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn axes_in_metres_and_radians_take_an_si_prefix_and_others_keep_their_unit() {
        assert_eq!(si_axis("RMS [m]", 4e-4), ("RMS [µm]".to_string(), 1e-6));
        assert_eq!(si_axis("RMS [m]", 1.2e-3), ("RMS [mm]".to_string(), 1e-3));
        assert_eq!(
            si_axis("twist [rad]", 0.02),
            ("twist [mrad]".to_string(), 1e-3)
        );
        assert_eq!(si_axis("RMS [m]", 0.5), ("RMS [m]".to_string(), 1.0));
        assert_eq!(si_axis("RMS [m/s²]", 1e-3), ("RMS [m/s²]".to_string(), 1.0));
        assert_eq!(si_axis("damping ratio (1)", 1e-3).1, 1.0);
        assert_eq!(si_axis("RMS [m]", 0.0).1, 1.0);
    }

    #[test]
    fn tick_labels_read_as_numbers_not_exponents() {
        assert_eq!(tick_label(1.8, 0.2, 2.0), "1.8");
        assert_eq!(tick_label(1.75, 0.05, 2.0), "1.75");
        assert_eq!(tick_label(0.004, 0.00088, 0.0045), "0.0040");
        assert_eq!(tick_label(120.0, 20.0, 200.0), "120");
        assert_eq!(tick_label(-2.776e-17, 0.05, 0.3), "0");
        assert_eq!(tick_label(-0.004, 0.001, 0.005), "-0.004");
        // One exponent per axis: the axis's.
        assert_eq!(tick_label(2.5e-4, 5e-5, 4e-4), "250e-6");
        assert_eq!(tick_label(5e-5, 5e-5, 4e-4), "50e-6");
        assert_eq!(tick_label(0.0, 5e-5, 4e-4), "0");
        assert_eq!(tick_label(3.2e6, 1e5, 4e6), "3.2e6");
        // Log axes: each decade label on its own.
        assert_eq!(tick_label(1e-6, 1e-6, 1e-6), "1e-6");
        assert_eq!(tick_label(100.0, 100.0, 100.0), "100");
        assert_eq!(tick_label(0.01, 0.01, 0.01), "0.01");
        assert_eq!(tick_label(f64::NAN, 1.0, 1.0), "");
    }
}
