//! A minimal log-log line plot written as SVG (no plotting dependency).

use std::fmt::Write;
use std::path::Path;

const COLORS: [&str; 6] = [
    "#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4", "#42d4f4",
];

/// Writes one polyline per series, both axes logarithmic.
pub fn write(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(&str, Vec<(f64, f64)>)],
) {
    let (width, height, left, right, top, bottom) = (720.0, 440.0, 70.0, 200.0, 40.0, 50.0);
    let all: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|(_, p)| p.iter().copied())
        .filter(|(x, y)| *x > 0.0 && *y > 0.0)
        .collect();
    if all.is_empty() {
        return;
    }
    let (lx0, lx1) = bounds(all.iter().map(|p| p.0.log10()));
    let (ly0, ly1) = bounds(all.iter().map(|p| p.1.log10()));
    let sx = |x: f64| left + (x.log10() - lx0) / (lx1 - lx0) * (width - left - right);
    let sy = |y: f64| height - bottom - (y.log10() - ly0) / (ly1 - ly0) * (height - top - bottom);
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(
        out,
        r#"<rect width="100%" height="100%" fill="white"/><text x="{}" y="22" font-size="15">{title}</text>"#,
        left
    );
    // Grid lines and labels at 1, 2 and 5 times each power of ten: across the plot at
    // the y ticks, labelled on its left, and up it at the x ticks, labelled below it.
    // Each tick: where its line crosses the other axis, where its label stands (on the
    // line's axis, then on the other one) and the label.
    let rows: Vec<_> = ticks(ly0, ly1)
        .map(|y| (sy(y), (left - 6.0, sy(y) + 4.0), label(y)))
        .collect();
    let columns: Vec<_> = ticks(lx0, lx1)
        .map(|x| (sx(x), (height - bottom + 16.0, sx(x)), label(x)))
        .collect();
    for ([a, b], (from, to), anchor, lines) in [
        (["x", "y"], (left, width - right), "end", rows),
        (["y", "x"], (top, height - bottom), "middle", columns),
    ] {
        for (at, (along, across), text) in lines {
            let _ = writeln!(
                out,
                r##"<line {a}1="{from}" {a}2="{to}" {b}1="{at:.1}" {b}2="{at:.1}" stroke="#ddd"/><text {a}="{along}" {b}="{across:.1}" text-anchor="{anchor}">{text}</text>"##
            );
        }
    }
    let _ = writeln!(
        out,
        r#"<text x="{}" y="{}" text-anchor="middle">{x_label}</text>"#,
        (left + width - right) / 2.0,
        height - 12.0
    );
    let _ = writeln!(
        out,
        r#"<text transform="translate(16,{}) rotate(-90)" text-anchor="middle">{y_label}</text>"#,
        (top + height - bottom) / 2.0
    );
    for (index, (name, points)) in series.iter().enumerate() {
        let color = COLORS[index % COLORS.len()];
        let path: Vec<String> = points
            .iter()
            .filter(|(x, y)| *x > 0.0 && *y > 0.0)
            .map(|(x, y)| format!("{:.1},{:.1}", sx(*x), sy(*y)))
            .collect();
        let _ = writeln!(
            out,
            r#"<polyline fill="none" stroke="{color}" stroke-width="2" points="{}"/>"#,
            path.join(" ")
        );
        for point in &path {
            let (x, y) = point.split_once(',').unwrap_or(("0", "0"));
            let _ = writeln!(out, r#"<circle cx="{x}" cy="{y}" r="3" fill="{color}"/>"#);
        }
        let ly = top + 16.0 + index as f64 * 18.0;
        let _ = writeln!(
            out,
            r#"<line x1="{}" x2="{}" y1="{ly}" y2="{ly}" stroke="{color}" stroke-width="3"/><text x="{}" y="{}">{name}</text>"#,
            width - right + 10.0,
            width - right + 30.0,
            width - right + 36.0,
            ly + 4.0
        );
    }
    out.push_str("</svg>\n");
    if let Err(error) = std::fs::write(path, out) {
        eprintln!("could not write {}: {error}", path.display());
    }
}

/// 1, 2 and 5 times the powers of ten between 10^low and 10^high (logarithms).
fn ticks(low: f64, high: f64) -> impl Iterator<Item = f64> {
    ((low.floor() as i32)..=(high.ceil() as i32))
        .flat_map(|decade| [1.0, 2.0, 5.0].map(|step| step * 10f64.powi(decade)))
        .filter(move |v| (low..=high).contains(&v.log10()))
}

fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if hi - lo < 1e-9 {
        (lo - 0.5, hi + 0.5)
    } else {
        (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
    }
}

fn label(value: f64) -> String {
    if value >= 1.0 {
        format!("{value:.0}")
    } else {
        format!("{}", (value * 1e6).round() / 1e6)
    }
}
