//! PNG plots of the loop report (plotters' bitmap backend into a buffer, encoded with `png`):
//! grouped bars, a reliability diagram and a line plot over labelled x positions. Text uses a
//! font that ships inside a crate (Ubuntu Light from `epaint_default_fonts`), so the plots look
//! the same on every machine and need no system fonts.

use anyhow::{Result, anyhow};
use std::ops::Range;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::FontStyle;

/// Width and height of every plot, pixels.
const SIZE: (u32, u32) = (800, 500);
const FONT: &str = "sans-serif";

/// Series colours, in order.
const COLOURS: [RGBColor; 4] =
    [RGBColor(70, 110, 180), RGBColor(225, 130, 45), RGBColor(60, 160, 90), RGBColor(170, 60, 60)];

fn font_ready() -> Result<()> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT).is_ok()
    });
    if ok { Ok(()) } else { Err(anyhow!("plot font could not be loaded")) }
}

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("drawing a plot: {e}")
}

/// Renders with `draw` into an RGB buffer and encodes it as PNG.
fn render(draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>) -> Result<()>) -> Result<Vec<u8>> {
    font_ready()?;
    let (w, h) = SIZE;
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        draw(&root)?;
        root.present().map_err(err)?;
    }
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header().map_err(err)?;
    writer.write_image_data(&rgb).map_err(err)?;
    writer.finish().map_err(err)?;
    Ok(out)
}

/// The chart every plot draws on: a plot's caption, ranges, axis texts and x ticks; margins,
/// label areas, fonts and the white light grid are the same everywhere.
struct Axes<'a> {
    title: &'a str,
    title_size: u32,
    x: Range<f64>,
    y: Range<f64>,
    /// Height of the area under the x axis, pixels.
    x_label_area: u32,
    x_desc: Option<&'a str>,
    y_desc: &'a str,
    /// Tick label size.
    label_size: u32,
    /// Vertical grid lines.
    x_mesh: bool,
    /// Number of x ticks and their text (default: plotters' ticks, numbered).
    x_ticks: Option<(usize, TickText<'a>)>,
}

/// The text of the x tick at a position.
type TickText<'a> = &'a dyn Fn(&f64) -> String;

type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Renders one plot: the chart of `axes` with its mesh, then `series`, then the legend at
/// `legend_at`.
fn plot(
    axes: &Axes<'_>,
    legend_at: SeriesLabelPosition,
    series: impl FnOnce(&mut Chart<'_, '_>) -> Result<()>,
) -> Result<Vec<u8>> {
    render(|root| {
        let mut chart = ChartBuilder::on(root)
            .caption(axes.title, (FONT, axes.title_size))
            .margin(16)
            .x_label_area_size(axes.x_label_area)
            .y_label_area_size(56)
            .build_cartesian_2d(axes.x.clone(), axes.y.clone())
            .map_err(err)?;
        let mut mesh = chart.configure_mesh();
        if !axes.x_mesh {
            mesh.disable_x_mesh();
        }
        mesh.light_line_style(WHITE);
        if let Some((n, text)) = axes.x_ticks {
            mesh.x_labels(n).x_label_formatter(text);
        }
        if let Some(d) = axes.x_desc {
            mesh.x_desc(d);
        }
        mesh.y_desc(axes.y_desc)
            .label_style((FONT, axes.label_size))
            .axis_desc_style((FONT, 16))
            .draw()
            .map_err(err)?;
        series(&mut chart)?;
        chart
            .configure_series_labels()
            .position(legend_at)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 15))
            .draw()
            .map_err(err)?;
        Ok(())
    })
}

/// Grouped bars in [0, 1]: one group per `groups` entry, one bar per series (name, one value
/// per group), values written above the bars; a missing value is written `n/a`.
pub fn bars(title: &str, y_label: &str, groups: &[String], series: &[(String, Vec<Option<f64>>)]) -> Result<Vec<u8>> {
    bars_with(title, y_label, groups, series, None)
}

/// One value and its interval (low, high), for [`bars_with_intervals`].
pub type WithInterval = Option<(f64, f64, f64)>;

/// Per series, per group: an interval (low, high).
type Intervals = [Vec<Option<(f64, f64)>>];

/// [`bars`] with an interval drawn on each bar (a whisker from low to high), the y axis taller
/// so that the legend sits above the bars.
pub fn bars_with_intervals(
    title: &str,
    y_label: &str,
    groups: &[String],
    series: &[(String, Vec<WithInterval>)],
) -> Result<Vec<u8>> {
    let values: Vec<(String, Vec<Option<f64>>)> =
        series.iter().map(|(n, v)| (n.clone(), v.iter().map(|x| x.map(|(v, _, _)| v)).collect())).collect();
    let intervals: Vec<Vec<Option<(f64, f64)>>> =
        series.iter().map(|(_, v)| v.iter().map(|x| x.map(|(_, lo, hi)| (lo, hi))).collect()).collect();
    bars_with(title, y_label, groups, &values, Some(&intervals))
}

fn bars_with(
    title: &str,
    y_label: &str,
    groups: &[String],
    series: &[(String, Vec<Option<f64>>)],
    intervals: Option<&Intervals>,
) -> Result<Vec<u8>> {
    let n = groups.len().max(1);
    let per = series.len().max(1);
    let group_names = |x: &f64| {
        let i = x.floor();
        if (x - i - 0.5).abs() < 1e-6 && i >= 0.0 {
            groups.get(i as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    };
    let axes = Axes {
        title,
        title_size: 24,
        x: 0.0..n as f64,
        y: 0.0..if intervals.is_some() { 1.3 } else { 1.05 },
        x_label_area: 40,
        x_desc: None,
        y_desc: y_label,
        label_size: 15,
        x_mesh: false,
        x_ticks: Some((n * 2 + 1, &group_names)),
    };
    plot(&axes, SeriesLabelPosition::UpperRight, |chart| {
        let width = 0.8 / per as f64;
        for (s, (name, values)) in series.iter().enumerate() {
            let colour = COLOURS[s % COLOURS.len()];
            let rects = values.iter().enumerate().filter_map(|(g, &v)| {
                let x0 = g as f64 + 0.1 + s as f64 * width;
                v.map(|v| Rectangle::new([(x0, 0.0), (x0 + width * 0.92, v.clamp(0.0, 1.0))], colour.filled()))
            });
            chart
                .draw_series(rects)
                .map_err(err)?
                .label(name.as_str())
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.filled()));
            let texts = values.iter().enumerate().map(|(g, &v)| {
                let x = g as f64 + 0.1 + (s as f64 + 0.2) * width;
                let (text, y) = v.map_or(("n/a".to_string(), 0.01), |v| (format!("{v:.2}"), v.clamp(0.0, 1.0) + 0.01));
                Text::new(text, (x, y), (FONT, 14).into_font())
            });
            chart.draw_series(texts).map_err(err)?;
            if let Some(iv) = intervals.and_then(|iv| iv.get(s)) {
                let whiskers = iv.iter().enumerate().filter_map(|(g, r)| {
                    let x = g as f64 + 0.1 + (s as f64 + 0.84) * width;
                    r.map(|(lo, hi)| {
                        PathElement::new(vec![(x, lo.clamp(0.0, 1.0)), (x, hi.clamp(0.0, 1.0))], BLACK.stroke_width(2))
                    })
                });
                chart.draw_series(whiskers).map_err(err)?;
            }
        }
        Ok(())
    })
}

/// A reliability diagram: mean observed against mean predicted per non-empty bin, the
/// diagonal, and the fraction of samples per bin as light bars.
pub fn reliability(title: &str, bins: &[gtpfa::attribution::metrics::ReliabilityBin]) -> Result<Vec<u8>> {
    let total: usize = bins.iter().map(|b| b.count).sum();
    let axes = Axes {
        title,
        title_size: 22,
        x: 0.0..1.0,
        y: 0.0..1.0,
        x_label_area: 44,
        x_desc: Some("predicted risk (mean per bin)"),
        y_desc: "observed target (mean per bin)",
        label_size: 15,
        x_mesh: true,
        x_ticks: None,
    };
    plot(&axes, SeriesLabelPosition::UpperLeft, |chart| {
        let grey = RGBColor(200, 200, 200);
        chart
            .draw_series(bins.iter().filter(|b| b.count > 0).map(|b| {
                let frac = b.count as f64 / total.max(1) as f64;
                Rectangle::new([(f64::from(b.lo), 0.0), (f64::from(b.hi), frac)], grey.mix(0.6).filled())
            }))
            .map_err(err)?
            .label("fraction of samples")
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], grey.filled()));
        chart
            .draw_series(LineSeries::new([(0.0, 0.0), (1.0, 1.0)], BLACK.mix(0.5).stroke_width(1)))
            .map_err(err)?
            .label("perfect calibration")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 14, y)], BLACK.mix(0.5)));
        let pts: Vec<(f64, f64)> = bins
            .iter()
            .filter(|b| b.count > 0)
            .map(|b| (f64::from(b.mean_predicted), f64::from(b.mean_observed)))
            .collect();
        let c = COLOURS[0];
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
            .map_err(err)?
            .label("risk head")
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 14, y)], c.stroke_width(2)));
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled()))).map_err(err)?;
        Ok(())
    })
}

/// Lines over labelled x positions (`x_names`, described by `x_desc`), values in [0, 1]; `None`
/// values are gaps.
pub fn lines(
    title: &str,
    x_desc: &str,
    y_label: &str,
    x_names: &[String],
    series: &[(String, Vec<Option<f64>>)],
) -> Result<Vec<u8>> {
    let n = x_names.len().max(1);
    let names = |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 {
            x_names.get(i as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    };
    let axes = Axes {
        title,
        title_size: 22,
        x: -0.5..(n as f64 - 0.5),
        y: 0.0..1.05,
        x_label_area: 44,
        x_desc: Some(x_desc),
        y_desc: y_label,
        label_size: 14,
        x_mesh: true,
        x_ticks: Some((n, &names)),
    };
    plot(&axes, SeriesLabelPosition::LowerLeft, |chart| {
        for (s, (name, values)) in series.iter().enumerate() {
            let c = COLOURS[s % COLOURS.len()];
            // One line per run of present values.
            let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
            for (i, v) in values.iter().enumerate() {
                match v {
                    Some(v) => runs.last_mut().map_or((), |r| r.push((i as f64, *v))),
                    None => runs.push(Vec::new()),
                }
            }
            for run in runs.iter().filter(|r| !r.is_empty()) {
                chart.draw_series(LineSeries::new(run.clone(), c.stroke_width(2))).map_err(err)?;
            }
            let pts: Vec<(f64, f64)> = runs.concat();
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))
                .map_err(err)?
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 14, y)], c.stroke_width(2)));
        }
        Ok(())
    })
}

/// Curves over a numeric x axis (e.g. loss per epoch), each series `(name, points)`; the y
/// axis spans 0 to the largest value.
pub fn curves(title: &str, x_desc: &str, y_desc: &str, series: &[(String, Vec<(f64, f64)>)]) -> Result<Vec<u8>> {
    let pts = series.iter().flat_map(|s| s.1.iter());
    let x_max = pts.clone().map(|p| p.0).fold(1.0f64, f64::max);
    let y_max = pts.map(|p| p.1).filter(|v| v.is_finite()).fold(1e-9f64, f64::max);
    let axes = Axes {
        title,
        title_size: 22,
        x: 0.0..x_max,
        y: 0.0..y_max * 1.05,
        x_label_area: 44,
        x_desc: Some(x_desc),
        y_desc,
        label_size: 14,
        x_mesh: false,
        x_ticks: None,
    };
    plot(&axes, SeriesLabelPosition::UpperRight, |chart| {
        for (s, (name, values)) in series.iter().enumerate() {
            let c = COLOURS[s % COLOURS.len()];
            chart
                .draw_series(LineSeries::new(values.iter().copied().filter(|p| p.1.is_finite()), c.stroke_width(2)))
                .map_err(err)?
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 14, y)], c.stroke_width(2)));
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut r = dec.read_info().expect("png header");
        let mut buf = vec![0; r.output_buffer_size().expect("size")];
        let info = r.next_frame(&mut buf).expect("png frame");
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    fn coloured(px: &[u8]) -> usize {
        px.chunks(3).filter(|p| !(p[0] == p[1] && p[1] == p[2])).count()
    }

    #[test]
    fn plots_decode_and_have_colour() {
        let b = bars(
            "success",
            "rate",
            &["a".into(), "b".into()],
            &[("once".into(), vec![Some(0.5), Some(1.0)]), ("end".into(), vec![Some(0.25), None])],
        )
        .expect("bars");
        let (w, h, px) = decode(&b);
        assert_eq!((w, h), SIZE);
        assert!(coloured(&px) > 1000, "bars are drawn");
        let bins: Vec<_> = (0..4)
            .map(|i| gtpfa::attribution::metrics::ReliabilityBin {
                lo: i as f32 / 4.0,
                hi: (i + 1) as f32 / 4.0,
                count: i + 1,
                mean_predicted: (i as f32 + 0.5) / 4.0,
                mean_observed: i as f32 / 4.0,
            })
            .collect();
        let (_, _, px) = decode(&reliability("rel", &bins).expect("reliability"));
        assert!(coloured(&px) > 200);
        let l = lines(
            "sweep",
            "θ",
            "F1",
            &["x".into(), "y".into(), "z".into()],
            &[("f".into(), vec![Some(0.2), None, Some(0.9)])],
        )
        .expect("lines");
        let (_, _, px) = decode(&l);
        assert!(coloured(&px) > 50);
        // Two falling curves over 300 epochs: drawn, and more colour for more curves.
        let curve = |k: f64| (1..=300).map(|e| (f64::from(e), k / f64::from(e))).collect::<Vec<_>>();
        let one = curves("loss", "epoch", "loss", &[("a".into(), curve(1.0))]).expect("curves");
        let two =
            curves("loss", "epoch", "loss", &[("a".into(), curve(1.0)), ("b".into(), curve(0.5))]).expect("curves");
        let (w, h, px1) = decode(&one);
        assert_eq!((w, h), SIZE);
        assert!(coloured(&decode(&two).2) > coloured(&px1) && coloured(&px1) > 300);
    }
}
