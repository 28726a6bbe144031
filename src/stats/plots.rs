//! The seed's Fig. 32 as pictures: the edge-length (eq. 6) and η' (eq. 10) histograms of a
//! mesh in metric space, written as self-contained SVG, with the seed's published figures of
//! example 4.1 marked beside ours when the metric is that example's (`shock:0.6`).
//!
//! The SVG is written by hand (no dependency). Each bar is a `<rect class="bar">` carrying
//! its bin (`data-lo`, `data-hi`) and count (`data-count`); bar heights are proportional to
//! the counts, the tallest bar's height being [`PLOT_HEIGHT`] times its share of the y axis.

use super::{Histogram, MeshStats};
use std::fmt::Write;

/// File name of the edge-length histogram inside a `--plots` directory.
pub const LENGTH_FILE: &str = "edge-lengths.svg";
/// File name of the η' histogram inside a `--plots` directory.
pub const QUALITY_FILE: &str = "quality.svg";

/// The two files `--plots TARGET` writes, edge lengths then η': inside TARGET when it is an
/// existing directory ([`LENGTH_FILE`], [`QUALITY_FILE`]), else TARGET as a prefix
/// (`TARGET-edge-lengths.svg`, `TARGET-quality.svg`) in a directory that must exist, so that
/// several meshes' plots can share one.
pub fn plot_paths(
    target: &std::path::Path,
) -> Result<(std::path::PathBuf, std::path::PathBuf), String> {
    if target.is_dir() {
        return Ok((target.join(LENGTH_FILE), target.join(QUALITY_FILE)));
    }
    let parent = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => std::path::Path::new("."),
    };
    let name = target.file_name().map(|n| n.to_string_lossy().into_owned());
    match name {
        Some(n) if parent.is_dir() => Ok((
            parent.join(format!("{n}-{LENGTH_FILE}")),
            parent.join(format!("{n}-{QUALITY_FILE}")),
        )),
        _ => Err(format!(
            "--plots {}: neither an existing directory nor a file prefix in one",
            target.display()
        )),
    }
}

/// Height of the plotting area, SVG user units (pixels).
pub const PLOT_HEIGHT: f64 = 260.0;
const PLOT_WIDTH: f64 = 620.0;
const LEFT: f64 = 70.0;
const TOP: f64 = 122.0;
const WIDTH: f64 = 720.0;
const HEIGHT: f64 = TOP + PLOT_HEIGHT + 60.0;

/// Where the open last bin `[3, ∞)` of the length histogram is drawn to, metric space.
const LENGTH_AXIS_END: f64 = 3.5;

/// The figures the seed publishes for its example 4.1 (§4.1, Fig. 32), fractions in [0, 1]
/// and η' intervals. Measured there on the adapted mesh of the unit cube under the shock of
/// eqs. 17-18 at `t = 0.6`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeedFig32 {
    /// Fraction of edges with metric length in `[0.7, 1.5]` (86 %).
    pub in_07_15: f64,
    /// Fraction of tets with η' > 0.1 (99.7 %).
    pub above_01: f64,
    /// The interval holding the worst η' (`[0.05, 0.1]`).
    pub worst: [f64; 2],
    /// The η' interval with the most tets (`[0.3, 0.4]`).
    pub peak: [f64; 2],
}

/// The seed's example 4.1 figures (§4.1: "86 % of the mesh edges have length at interval
/// [0.7, 1.5] … the worst mean ratio value is at interval [0.05, 0.1], and 99.7 % tetrahedra
/// have shape greater than 0.1 … the shape interval with the peak number of tetrahedra is
/// [0.3, 0.4]").
pub const SEED_EXAMPLE_41: SeedFig32 = SeedFig32 {
    in_07_15: 0.86,
    above_01: 0.997,
    worst: [0.05, 0.1],
    peak: [0.3, 0.4],
};

/// The seed's figures that apply to a metric described as `metric` (a SPEC or
/// [`MetricSource::describe`](crate::metric::MetricSource::describe)): those of example 4.1
/// for the shock at `t = 0.6`, none otherwise (the seed publishes no histogram for its other
/// cases, nor for the re-adaptation to `t = 0.62`).
pub fn seed_figures_for(metric: &str) -> Option<SeedFig32> {
    let t: f64 = metric.strip_prefix("shock:")?.trim().parse().ok()?;
    (t == 0.6).then_some(SEED_EXAMPLE_41)
}

/// Escape text for an SVG text node or a double-quoted attribute.
fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            c if (c as u32) < 0x20 && c != '\t' => o.push(' '),
            c => o.push(c),
        }
    }
    o
}

fn pct(x: f64) -> String {
    format!("{:.1} %", 100.0 * x)
}

/// One histogram figure: a linear x axis over `[x0, x1]` and bars of `hist` whose last bin
/// ends at `last_hi`.
struct Figure {
    svg: String,
    x0: f64,
    x1: f64,
}

impl Figure {
    fn new(title: &str, subtitle: &str, x0: f64, x1: f64) -> Self {
        let mut svg = String::new();
        let _ = writeln!(
            svg,
            r##"<?xml version="1.0" encoding="UTF-8"?>
<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{HEIGHT}" viewBox="0 0 {WIDTH} {HEIGHT}" font-family="sans-serif" font-size="12">
<rect x="0" y="0" width="{WIDTH}" height="{HEIGHT}" fill="white"/>
<text x="{LEFT}" y="22" font-size="15" font-weight="bold">{}</text>
<text x="{LEFT}" y="40" fill="#444">{}</text>"##,
            esc(title),
            esc(subtitle)
        );
        Figure { svg, x0, x1 }
    }

    fn x(&self, v: f64) -> f64 {
        LEFT + PLOT_WIDTH * (v.clamp(self.x0, self.x1) - self.x0) / (self.x1 - self.x0)
    }

    /// A shaded band over `[lo, hi]` on the x axis, of opacity `opacity` (drawn before the
    /// bars, it stays behind them).
    fn band(&mut self, lo: f64, hi: f64, fill: &str, opacity: f64, class: &str) {
        let (a, b) = (self.x(lo), self.x(hi));
        let _ = writeln!(
            self.svg,
            r#"<rect class="{class}" data-lo="{lo}" data-hi="{hi}" x="{a:.2}" y="{TOP}" width="{:.2}" height="{PLOT_HEIGHT}" fill="{fill}" fill-opacity="{opacity}"/>"#,
            b - a
        );
    }

    /// A vertical line at `v`.
    fn vline(&mut self, v: f64, stroke: &str, dash: &str, class: &str) {
        let x = self.x(v);
        let _ = writeln!(
            self.svg,
            r#"<line class="{class}" data-at="{v}" x1="{x:.2}" y1="{}" x2="{x:.2}" y2="{}" stroke="{stroke}" stroke-width="2" stroke-dasharray="{dash}"/>"#,
            TOP - 6.0,
            TOP + PLOT_HEIGHT
        );
    }

    /// The bars of `hist` (bin `i` over `[edges[i], edges[i+1])`, the last up to `last_hi`),
    /// as percentages of the histogram's total, with the y axis and its grid.
    fn bars(&mut self, hist: &Histogram, last_hi: f64, y_label: &str) {
        let total: usize = hist.counts.iter().sum();
        let top_frac = hist
            .counts
            .iter()
            .map(|&c| c as f64 / total.max(1) as f64)
            .fold(0.0f64, f64::max);
        // The y axis ends at the next multiple of 10 % above the tallest bar.
        let y_max = ((top_frac * 10.0).ceil() / 10.0).clamp(0.1, 1.0);
        for k in 0..=((y_max * 10.0).round() as usize) {
            let f = k as f64 / 10.0;
            let y = TOP + PLOT_HEIGHT * (1.0 - f / y_max);
            let _ = writeln!(
                self.svg,
                r##"<line x1="{LEFT}" y1="{y:.2}" x2="{:.2}" y2="{y:.2}" stroke="#ddd"/>
<text x="{:.2}" y="{:.2}" text-anchor="end">{:.0} %</text>"##,
                LEFT + PLOT_WIDTH,
                LEFT - 6.0,
                y + 4.0,
                100.0 * f
            );
        }
        let _ = writeln!(
            self.svg,
            r#"<text class="y-axis" data-max="{y_max}" transform="translate(18 {:.2}) rotate(-90)" text-anchor="middle">{}</text>"#,
            TOP + PLOT_HEIGHT / 2.0,
            esc(y_label)
        );
        for (i, &c) in hist.counts.iter().enumerate() {
            let lo = hist.edges[i];
            let hi = hist.edges.get(i + 1).copied().unwrap_or(last_hi);
            let frac = c as f64 / total.max(1) as f64;
            let h = PLOT_HEIGHT * frac / y_max;
            let (a, b) = (self.x(lo), self.x(hi));
            let _ = writeln!(
                self.svg,
                r##"<rect class="bar" data-lo="{lo}" data-hi="{hi}" data-count="{c}" x="{:.2}" y="{:.4}" width="{:.2}" height="{h:.4}" fill="#4a78b5" fill-opacity="0.85" stroke="#1d3d66"/>"##,
                a + 1.0,
                TOP + PLOT_HEIGHT - h,
                (b - a - 2.0).max(0.5)
            );
            if c > 0 {
                let _ = writeln!(
                    self.svg,
                    r#"<text x="{:.2}" y="{:.2}" text-anchor="middle" font-size="10">{}</text>"#,
                    (a + b) / 2.0,
                    TOP + PLOT_HEIGHT - h - 3.0,
                    pct(frac)
                );
            }
        }
    }

    /// The x axis with labelled ticks at `ticks` (value, label) and a caption.
    fn x_axis(&mut self, ticks: &[(f64, String)], caption: &str) {
        let y = TOP + PLOT_HEIGHT;
        let _ = writeln!(
            self.svg,
            r#"<line x1="{LEFT}" y1="{y}" x2="{:.2}" y2="{y}" stroke="black"/>
<line x1="{LEFT}" y1="{TOP}" x2="{LEFT}" y2="{y}" stroke="black"/>"#,
            LEFT + PLOT_WIDTH
        );
        for (v, label) in ticks {
            let x = self.x(*v);
            let _ = writeln!(
                self.svg,
                r#"<line x1="{x:.2}" y1="{y}" x2="{x:.2}" y2="{}" stroke="black"/>
<text x="{x:.2}" y="{}" text-anchor="middle">{}</text>"#,
                y + 5.0,
                y + 18.0,
                esc(label)
            );
        }
        let _ = writeln!(
            self.svg,
            r#"<text x="{:.2}" y="{}" text-anchor="middle">{}</text>"#,
            LEFT + PLOT_WIDTH / 2.0,
            y + 40.0,
            esc(caption)
        );
    }

    /// Legend lines under the title: (swatch colour, text).
    fn legend(&mut self, lines: &[(&str, String)]) {
        for (k, (colour, text)) in lines.iter().enumerate() {
            let y = 58.0 + 15.0 * k as f64;
            let _ = writeln!(
                self.svg,
                r#"<rect x="{LEFT}" y="{}" width="10" height="10" fill="{colour}"/>
<text class="legend" x="{}" y="{y}">{}</text>"#,
                y - 9.0,
                LEFT + 16.0,
                esc(text)
            );
        }
    }

    fn finish(mut self) -> String {
        self.svg.push_str("</svg>\n");
        self.svg
    }
}

/// The edge-length histogram of `stats` (metric space, eq. 6) as SVG: the bins of
/// [`super::LENGTH_BINS`] on a linear axis (the open last bin drawn up to 3.5), the band
/// `[l_low, l_up]` shaded and `[0.7, 1.5]` dashed, each with our fraction of edges in it, and
/// the seed's 86 % beside ours when `seed` is given. `title` names the mesh.
pub fn length_svg(stats: &MeshStats, seed: Option<&SeedFig32>, title: &str) -> String {
    let l = &stats.length;
    let mut fig = Figure::new(
        title,
        &format!(
            "edge length in metric space (seed eq. 6, Fig. 32a): {} edges, min {:.3}, max {:.3}, mean {:.3}",
            stats.edges, l.min, l.max, l.mean
        ),
        0.0,
        LENGTH_AXIS_END,
    );
    fig.band(stats.l_low, stats.l_up, "#d6f0d0", 1.0, "band");
    fig.bars(&l.histogram, LENGTH_AXIS_END, "% of edges");
    fig.vline(0.7, "#c05000", "6 3", "mark-07");
    fig.vline(1.5, "#c05000", "6 3", "mark-15");
    let seed_text = seed.map_or(String::new(), |s| {
        format!(", the seed's adapted mesh {}", pct(s.in_07_15))
    });
    fig.legend(&[
        (
            "#d6f0d0",
            format!(
                "desired band [{:.3}, {:.3}]: ours {}",
                stats.l_low,
                stats.l_up,
                pct(l.in_band)
            ),
        ),
        (
            "#c05000",
            format!("[0.7, 1.5] (dashed): ours {}{seed_text}", pct(l.in_07_15)),
        ),
    ]);
    let ticks: Vec<(f64, String)> = super::LENGTH_BINS
        .iter()
        .map(|&e| (e, format!("{e}")))
        .chain([(LENGTH_AXIS_END, "∞".to_string())])
        .collect();
    fig.x_axis(&ticks, "edge length in metric space");
    fig.finish()
}

/// The η' histogram of `stats` (metric space, eq. 10) as SVG: ten bins on [0, 1], the
/// threshold 0.1 with our fraction of tets above it and our worst η' marked; with `seed`, the
/// seed's interval of the worst η' shaded, its peak bin outlined and its 99.7 % beside ours.
/// `title` names the mesh.
pub fn quality_svg(stats: &MeshStats, seed: Option<&SeedFig32>, title: &str) -> String {
    let q = &stats.quality;
    let mut fig = Figure::new(
        title,
        &format!(
            "mean ratio cubed η' in metric space (seed eq. 10, Fig. 32b): {} tets, mean {:.3}",
            stats.tets - stats.inverted_tets,
            q.mean
        ),
        0.0,
        1.0,
    );
    fig.bars(&q.histogram, 1.0, "% of tets");
    if let Some(s) = seed {
        fig.band(s.worst[0], s.worst[1], "#f5a623", 0.45, "seed-worst");
    }
    fig.vline(0.1, "#c05000", "6 3", "mark-01");
    fig.vline(q.min, "#c00000", "2 2", "worst");
    let mut lines = vec![
        (
            "#c05000",
            format!(
                "η' > 0.1 (dashed): ours {}{}",
                pct(q.above_01),
                seed.map_or(String::new(), |s| format!(
                    ", the seed's adapted mesh {}",
                    pct(s.above_01)
                ))
            ),
        ),
        ("#c00000", format!("worst η' (dotted): ours {:.3e}", q.min)),
    ];
    if let Some(s) = seed {
        lines.push((
            "#f5a623",
            format!(
                "the seed's worst η' lies in [{}, {}]",
                s.worst[0], s.worst[1]
            ),
        ));
        let (a, b) = (fig.x(s.peak[0]), fig.x(s.peak[1]));
        let _ = writeln!(
            fig.svg,
            r##"<rect class="seed-peak" data-lo="{}" data-hi="{}" x="{a:.2}" y="{TOP}" width="{:.2}" height="{PLOT_HEIGHT}" fill="none" stroke="#2a8a2a" stroke-width="2" stroke-dasharray="4 2"/>"##,
            s.peak[0],
            s.peak[1],
            b - a
        );
        lines.push((
            "#2a8a2a",
            format!(
                "the seed's peak bin [{}, {}] (outlined)",
                s.peak[0], s.peak[1]
            ),
        ));
    }
    fig.legend(&lines);
    let ticks: Vec<(f64, String)> = (0..=10)
        .map(|i| (i as f64 / 10.0, format!("{:.1}", i as f64 / 10.0)))
        .collect();
    fig.x_axis(&ticks, "η' in metric space");
    fig.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;
    use crate::metric::Metric;
    use crate::stats::mesh_stats;

    fn attr(n: &roxmltree::Node, a: &str) -> f64 {
        n.attribute(a).unwrap().parse().unwrap()
    }

    /// Parses `svg` as XML and checks that its bars carry `hist`'s bins and counts, with
    /// heights proportional to the counts.
    fn check_bars(svg: &str, hist: &Histogram) {
        let doc = roxmltree::Document::parse(svg).expect("the SVG is well-formed XML");
        assert_eq!(doc.root_element().tag_name().name(), "svg");
        let bars: Vec<_> = doc
            .descendants()
            .filter(|n| n.attribute("class") == Some("bar"))
            .collect();
        assert_eq!(bars.len(), hist.counts.len());
        let total: usize = hist.counts.iter().sum();
        let y_max: f64 = doc
            .descendants()
            .find(|n| n.attribute("class") == Some("y-axis"))
            .map(|n| attr(&n, "data-max"))
            .unwrap();
        let mut tallest = 0.0f64;
        for (b, (&c, &lo)) in bars.iter().zip(hist.counts.iter().zip(&hist.edges)) {
            assert_eq!(b.attribute("data-count").unwrap(), c.to_string());
            assert_eq!(attr(b, "data-lo"), lo);
            let want = PLOT_HEIGHT * c as f64 / total as f64 / y_max;
            assert!((attr(b, "height") - want).abs() < 1e-3, "{c}: {want}");
            // The bar stands on the x axis.
            assert!((attr(b, "y") + attr(b, "height") - (TOP + PLOT_HEIGHT)).abs() < 1e-3);
            tallest = tallest.max(attr(b, "height"));
        }
        assert!(tallest <= PLOT_HEIGHT + 1e-9 && tallest > 0.5 * PLOT_HEIGHT);
    }

    fn grid_stats() -> MeshStats {
        let n = 3;
        let m = fixtures::kuhn_grid(n);
        // A size that puts the edges of the grid in three different bins.
        let metrics = vec![Metric::isotropic(0.8 / n as f64).unwrap(); m.vert_capacity()];
        mesh_stats(&m, &metrics, 0.5f64.sqrt(), 2f64.sqrt())
    }

    #[test]
    fn bars_match_the_histogram_counts() {
        let s = grid_stats();
        assert!(s.length.histogram.counts.iter().filter(|c| **c > 0).count() >= 2);
        check_bars(&length_svg(&s, None, "grid"), &s.length.histogram);
        check_bars(&quality_svg(&s, None, "grid"), &s.quality.histogram);
        // Uneven counts, set by hand, including an empty bin.
        let mut s = s;
        s.quality.histogram.counts = vec![0, 3, 1, 7, 0, 0, 2, 9, 4, 1];
        check_bars(&quality_svg(&s, None, "grid"), &s.quality.histogram);
    }

    #[test]
    fn seed_figures_are_marked_only_for_example_41() {
        assert_eq!(seed_figures_for("shock:0.6"), Some(SEED_EXAMPLE_41));
        assert_eq!(seed_figures_for("shock:0.62"), None);
        assert_eq!(seed_figures_for("iso:0.6"), None);
        let s = grid_stats();
        let seed = seed_figures_for("shock:0.6");
        let with = quality_svg(&s, seed.as_ref(), "cube");
        let without = quality_svg(&s, None, "cube");
        let doc = roxmltree::Document::parse(&with).unwrap();
        let has = |class: &str| {
            doc.descendants()
                .any(|n| n.attribute("class") == Some(class))
        };
        assert!(has("seed-worst") && has("seed-peak"));
        assert!(with.contains("the seed's adapted mesh 99.7 %") && !without.contains("the seed"));
        let len = length_svg(&s, seed.as_ref(), "cube");
        assert!(len.contains("the seed's adapted mesh 86.0 %"), "{len}");
        // Our own figure is printed beside the seed's.
        assert!(len.contains(&format!("ours {}", pct(s.length.in_07_15))));
    }

    #[test]
    fn titles_are_escaped() {
        let s = grid_stats();
        let svg = length_svg(&s, None, "a<b & \"c\".msh");
        roxmltree::Document::parse(&svg).expect("well-formed despite the title");
        assert!(svg.contains("a&lt;b &amp; &quot;c&quot;.msh"));
    }
}
