//! PNG charts for the reports and run folders: line charts (training curves)
//! and bar charts (Table I), drawn by plotters into a pixel buffer and
//! encoded by `image`. Text uses the bundled DejaVu Sans Mono, so charts
//! look the same on every machine.

use std::sync::Once;

use image::RgbImage;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{register_font, FontStyle};

const FONT: &str = "sans-serif";
const WIDTH: u32 = 960;
const HEIGHT: u32 = 420;
const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

fn register() {
    static FONT_ONCE: Once = Once::new();
    FONT_ONCE.call_once(|| {
        let bytes = include_bytes!("../assets/DejaVuSansMono.ttf");
        // The font is bundled and known to parse; a failure would only lose text.
        let _ = register_font(FONT, FontStyle::Normal, bytes);
    });
}

/// A named line of `(x, y)` points.
#[derive(Clone, Debug)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

/// One panel of a line chart.
#[derive(Clone, Debug)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-6);
    (lo - pad, hi + pad)
}

fn image_of(buffer: Vec<u8>, width: u32, height: u32) -> RgbImage {
    RgbImage::from_raw(width, height, buffer).expect("the buffer has width * height pixels")
}

/// Panels side by side, each with its lines and a legend.
pub fn line_chart(panels: &[Panel]) -> Result<RgbImage, String> {
    let width = WIDTH * panels.len().max(1) as u32 / 2 + WIDTH / 2;
    line_chart_sized(panels, width, HEIGHT)
}

/// [`line_chart`] at a given size in pixels.
pub fn line_chart_sized(panels: &[Panel], w: u32, h: u32) -> Result<RgbImage, String> {
    register();
    let mut buffer = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let areas = root.split_evenly((1, panels.len().max(1)));
        for (panel, area) in panels.iter().zip(&areas) {
            let points = || panel.series.iter().flat_map(|s| s.points.iter());
            let (x0, x1) = range(points().map(|p| p.0));
            let (y0, y1) = range(points().map(|p| p.1));
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, (FONT, 20))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc(&panel.x_label)
                .y_desc(&panel.y_label)
                .label_style((FONT, 14))
                .draw()
                .map_err(|e| e.to_string())?;
            for (i, series) in panel.series.iter().enumerate() {
                let colour = COLOURS[i % COLOURS.len()];
                let finite: Vec<(f64, f64)> = series
                    .points
                    .iter()
                    .copied()
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                    .collect();
                chart
                    .draw_series(LineSeries::new(
                        finite.iter().copied(),
                        colour.stroke_width(2),
                    ))
                    .map_err(|e| e.to_string())?
                    .label(&series.name)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                    });
                chart
                    .draw_series(finite.iter().map(|&p| Circle::new(p, 3, colour.filled())))
                    .map_err(|e| e.to_string())?;
            }
            chart
                .configure_series_labels()
                .label_font((FONT, 14))
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(image_of(buffer, w, h))
}

/// Vertical bars, one per `(label, value)`, the value printed on each.
pub fn bar_chart(title: &str, y_label: &str, bars: &[(String, f64)]) -> Result<RgbImage, String> {
    register();
    let (w, h) = (WIDTH, HEIGHT);
    let mut buffer = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let top = bars
            .iter()
            .map(|b| b.1)
            .filter(|v| v.is_finite())
            .fold(0.0f64, f64::max)
            .max(1e-6)
            * 1.15;
        // A segmented range a..b has b - a + 1 segments.
        let last = bars.len().max(1) as i32 - 1;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT, 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((0..last).into_segmented(), 0.0..top)
            .map_err(|e| e.to_string())?;
        let labels: Vec<String> = bars.iter().map(|b| b.0.clone()).collect();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .y_desc(y_label)
            .label_style((FONT, 14))
            .x_label_formatter(&|x| match x {
                SegmentValue::CenterOf(i) => labels.get(*i as usize).cloned().unwrap_or_default(),
                _ => String::new(),
            })
            .draw()
            .map_err(|e| e.to_string())?;
        for (i, (_, value)) in bars.iter().enumerate() {
            let i = i as i32;
            let colour = COLOURS[i as usize % COLOURS.len()];
            let mut bar = Rectangle::new(
                [
                    (SegmentValue::Exact(i), 0.0),
                    (SegmentValue::Exact(i + 1), *value),
                ],
                colour.mix(0.85).filled(),
            );
            bar.set_margin(0, 0, 16, 16);
            chart
                .draw_series(std::iter::once(bar))
                .map_err(|e| e.to_string())?;
            let style =
                TextStyle::from((FONT, 15).into_font()).pos(Pos::new(HPos::Center, VPos::Bottom));
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{value:.1}"),
                    (SegmentValue::CenterOf(i), *value + top * 0.01),
                    style,
                )))
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(image_of(buffer, w, h))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inked(image: &RgbImage) -> usize {
        image.pixels().filter(|p| p.0 != [255, 255, 255]).count()
    }

    #[test]
    fn a_line_chart_draws_its_lines() {
        let panel = |series: Vec<Series>| Panel {
            title: "loss".into(),
            x_label: "epoch".into(),
            y_label: "loss".into(),
            series,
        };
        let empty = line_chart(&[panel(vec![])]).unwrap();
        let lines = line_chart(&[panel(vec![
            Series {
                name: "train".into(),
                points: vec![(0.0, 3.0), (1.0, 2.0), (2.0, 1.5)],
            },
            Series {
                name: "val".into(),
                points: vec![(0.0, 2.5), (1.0, f64::NAN), (2.0, 2.0)],
            },
        ])])
        .unwrap();
        assert_eq!(lines.dimensions(), empty.dimensions());
        assert!(inked(&empty) > 500, "axes, grid and text are drawn");
        let coloured =
            |image: &RgbImage, colour: [u8; 3]| image.pixels().filter(|p| p.0 == colour).count();
        for colour in [[31, 119, 180], [255, 127, 14]] {
            assert_eq!(coloured(&empty, colour), 0);
            assert!(coloured(&lines, colour) > 100, "{colour:?} is drawn");
        }
    }

    #[test]
    fn a_bar_chart_is_as_tall_as_its_values() {
        let low = bar_chart("NA", "%", &[("a".into(), 1.0), ("b".into(), 1.0)]).unwrap();
        let high = bar_chart("NA", "%", &[("a".into(), 1.0), ("b".into(), 3.0)]).unwrap();
        // The first bar, in the first colour mixed with white.
        let first = |image: &RgbImage| {
            image
                .pixels()
                .filter(|p| p.0[0] < 100 && (120..160).contains(&p.0[1]) && p.0[2] > 170)
                .count()
        };
        // Scaled to the largest value: beside a bar three times as tall, a
        // third of the height.
        let ratio = first(&high) as f64 / first(&low) as f64;
        assert!((0.25..0.42).contains(&ratio), "{ratio}");
    }
}
