//! The fleet's parameter drift (`identify --batch ... --plot`): Bl with
//! its 95 % interval against each recording's start time and against its
//! mean temperature, one series per car and corner. The car is the rig
//! name the batch table's `rig` column holds (a fleet records each car
//! with its own rig file). Drawn from the table's typed rows, so a
//! resumed table's older rows are drawn too. Pure: rows in, image bytes
//! out; the CLI reads the table and writes the file.

use super::plot::{Area, Figure, PlotError, palette};
use crate::identify::batch::Cell;
use plotters::prelude::*;
use std::collections::BTreeMap;

/// One fitted row's Bl.
#[derive(Clone, Debug, PartialEq)]
pub struct DriftPoint {
    /// "car corner": the rig name, and the corner where it has several.
    pub series: String,
    /// The recording's start, s since the Unix epoch (none: not recorded).
    pub start_s: Option<f64>,
    pub temperature_mean: Option<f64>,
    pub bl_tm: f64,
    pub ci95: [f64; 2],
}

/// The rows of a batch table (over `columns`) that fitted `bl_tm`; rows
/// with an error or without a finite Bl are left out (counted in the
/// second value).
pub fn points(columns: &[String], rows: &[Vec<Cell>]) -> (Vec<DriftPoint>, usize) {
    let at = |name: &str| columns.iter().position(|c| c == name);
    let text = |row: &[Cell], k: Option<usize>| match k.and_then(|k| row.get(k)) {
        Some(Cell::Text(s)) => s.clone(),
        _ => String::new(),
    };
    let float = |row: &[Cell], k: Option<usize>| match k.and_then(|k| row.get(k)) {
        Some(Cell::Float(v)) if v.is_finite() => Some(*v),
        Some(Cell::Integer(v)) => Some(*v as f64),
        _ => None,
    };
    let (mut out, mut left_out) = (Vec::new(), 0);
    for row in rows {
        let bl = float(row, at("bl_tm"));
        let (Some(bl), true) = (bl, text(row, at("error")).is_empty()) else {
            left_out += 1;
            continue;
        };
        let (rig, corner) = (text(row, at("rig")), text(row, at("corner")));
        out.push(DriftPoint {
            series: if corner.is_empty() {
                rig
            } else {
                format!("{rig} {corner}")
            },
            start_s: parse_utc(&text(row, at("start_time"))),
            temperature_mean: float(row, at("temperature_mean")),
            bl_tm: bl,
            ci95: [
                float(row, at("bl_tm_ci95_low")).unwrap_or(bl),
                float(row, at("bl_tm_ci95_high")).unwrap_or(bl),
            ],
        });
    }
    (out, left_out)
}

/// `YYYY-MM-DDTHH:MM:SS[.fff]Z` (as `recording::utc` writes it) in s
/// since the Unix epoch; H. Hinnant's `days_from_civil`.
pub fn parse_utc(text: &str) -> Option<f64> {
    let t = text.strip_suffix('Z')?;
    let (date, time) = t.split_once('T')?;
    let mut d = date.split('-').map(|p| p.parse::<i64>().ok());
    let (y, m, day) = (d.next()??, d.next()??, d.next()??);
    let mut hms = time.split(':');
    let (h, mi) = (
        hms.next()?.parse::<i64>().ok()?,
        hms.next()?.parse::<i64>().ok()?,
    );
    let s: f64 = hms.next()?.parse().ok()?;
    if !(1..=12).contains(&m) || !(1..=31).contains(&day) {
        return None;
    }
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + day - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    Some((days * 86_400 + h * 3600 + mi * 60) as f64 + s)
}

/// The two panels: Bl against hours since the first recording, and
/// against the mean temperature (or a note that none was recorded).
pub struct Drift<'a> {
    pub points: &'a [DriftPoint],
}

impl Figure for Drift<'_> {
    fn size(&self) -> (u32, u32) {
        (1200, 560)
    }

    fn draw<DB: DrawingBackend>(&self, root: &Area<DB>) -> Result<(), PlotError>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let (left, right) = root.split_horizontally(600);
        let first = self
            .points
            .iter()
            .filter_map(|p| p.start_s)
            .fold(f64::INFINITY, f64::min);
        let title = |what: &str| format!("Bl across the fleet against {what}");
        if first.is_finite() {
            let at = |p: &DriftPoint| p.start_s.map(|s| (s - first) / 3600.0);
            panel(
                &left,
                self.points,
                &at,
                &title("time"),
                "hours since the first recording",
            )?;
        } else {
            note(&left, &title("time"), "no recording has a start time")?;
        }
        if self.points.iter().any(|p| p.temperature_mean.is_some()) {
            let at = |p: &DriftPoint| p.temperature_mean;
            panel(
                &right,
                self.points,
                &at,
                &title("temperature"),
                "temperature mean",
            )?;
        } else {
            note(
                &right,
                &title("temperature"),
                "no temperature was recorded (no channel of quantity temperature)",
            )?;
        }
        Ok(())
    }
}

fn note<DB: DrawingBackend>(area: &Area<DB>, title: &str, text: &str) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let area = area.titled(title, ("sans-serif", 18))?;
    area.draw(&Text::new(text.to_string(), (30, 200), ("sans-serif", 15)))?;
    Ok(())
}

/// Bl with its 95 % interval as error bars against `x`, a colour and a
/// legend entry per series.
fn panel<DB: DrawingBackend>(
    area: &Area<DB>,
    points: &[DriftPoint],
    x: &dyn Fn(&DriftPoint) -> Option<f64>,
    title: &str,
    x_label: &str,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let shown: Vec<(f64, &DriftPoint)> = points
        .iter()
        .filter_map(|p| Some((x(p).filter(|v| v.is_finite())?, p)))
        .collect();
    let span = |v: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        let pad = ((hi - lo) * 0.05).max(lo.abs().max(1e-9) * 0.01);
        (lo - pad)..(hi + pad)
    };
    if shown.is_empty() {
        return Err(PlotError::Empty { what: title.into() });
    }
    let xr = span(&mut shown.iter().map(|s| s.0));
    let yr = span(
        &mut shown
            .iter()
            .flat_map(|s| [s.1.ci95[0], s.1.ci95[1], s.1.bl_tm]),
    );
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(xr, yr)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc("bl_tm, T m (95 % interval)")
        .draw()?;
    let mut series: BTreeMap<&str, Vec<(f64, &DriftPoint)>> = BTreeMap::new();
    for (v, p) in &shown {
        series.entry(p.series.as_str()).or_default().push((*v, p));
    }
    for (i, (name, pts)) in series.iter().enumerate() {
        let colour = palette(i);
        // The interval as a vertical bar (plotters' ErrorBar is behind a
        // feature this build does not enable).
        chart
            .draw_series(pts.iter().map(|(v, p)| {
                PathElement::new(
                    vec![(*v, p.ci95[0]), (*v, p.ci95[1])],
                    colour.stroke_width(2),
                )
            }))?
            .label(name.to_string())
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, colour.filled()));
        chart.draw_series(
            pts.iter()
                .map(|(v, p)| Circle::new((*v, p.bl_tm), 3, colour.filled())),
        )?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn start_times_parse_as_utc_writes_them() {
        for t_ns in [0_i64, 1_781_526_529_430_000_000, 951_782_400_000_000_000] {
            let text = crate::recording::utc(t_ns);
            let s = parse_utc(&text).expect(&text);
            assert!((s - t_ns as f64 * 1e-9).abs() < 1e-3, "{text}: {s}");
        }
        assert_eq!(parse_utc(""), None);
        assert_eq!(parse_utc("2026-13-01T00:00:00Z"), None);
    }

    #[test]
    fn without_a_temperature_the_panel_says_so_and_failed_rows_are_left_out() {
        let columns: Vec<String> = crate::identify::batch::columns(&["bl_tm".to_string()]);
        let row = |start: &str, bl: Option<f64>, error: &str| {
            columns
                .iter()
                .map(|c| match c.as_str() {
                    "rig" => Cell::Text("car-a".into()),
                    "corner" => Cell::Text(String::new()),
                    "start_time" => Cell::Text(start.into()),
                    "bl_tm" => bl.map_or(Cell::Null, Cell::Float),
                    "error" if !error.is_empty() => Cell::Text(error.into()),
                    _ => Cell::Null,
                })
                .collect::<Vec<_>>()
        };
        let rows = [
            row("2026-12-15T10:00:00.000Z", Some(2.8), ""),
            row("2026-12-15T12:00:00.000Z", Some(2.7), ""),
            row("2026-12-15T13:00:00.000Z", None, "no base motion"),
        ];
        let (points, left_out) = points(&columns, &rows);
        assert_eq!((points.len(), left_out), (2, 1));
        assert_eq!(
            points[1].start_s.map(|s| s - points[0].start_s.unwrap()),
            Some(7200.0)
        );
        assert_eq!(points[0].series, "car-a");
        let svg = Drift { points: &points }
            .render(super::super::plot::Format::Svg)
            .unwrap();
        let svg = String::from_utf8(svg).unwrap();
        assert!(svg.contains("no temperature was recorded"), "{svg}");
        assert!(svg.contains("hours since the first recording"));
    }
}
