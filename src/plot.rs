//! Figures people would rather look at than read: a touchdown (force, arm
//! compression and bus velocity against time, like the study's Fig. 4), the
//! lab comparison of the impact laws (like its Fig. 1), and the angle-of-
//! repose pile and table of `twin calibrate repose`. PNG via plotters
//! with an embedded font (DejaVu Sans), so no system fonts are needed.
//! May use: `record` (bag data), `laws` (lab predictions), `regolith` (repose results).

use crate::laws::lab::CasePrediction;
use crate::record::BagData;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// A plotting failure, naming the output file.
#[derive(Debug, thiserror::Error)]
#[error("{file}: cannot draw: {msg}")]
pub struct PlotError {
    pub file: String,
    pub msg: String,
}

fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

fn perr(out: &Path) -> impl Fn(&dyn std::fmt::Display) -> PlotError + '_ {
    move |e| PlotError {
        file: out.display().to_string(),
        msg: e.to_string(),
    }
}

type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A panel of a time series: time on x, `y_desc` on y, the panels' margins and fonts.
fn time_panel<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, plotters::coord::Shift>,
    t: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    y_desc: &str,
    e: &dyn Fn(&dyn std::fmt::Display) -> PlotError,
) -> Result<Chart<'a, DB>, PlotError> {
    let mut c = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(70)
        .build_cartesian_2d(t, y)
        .map_err(|x| e(&x))?;
    c.configure_mesh()
        .x_desc("time (s)")
        .y_desc(y_desc)
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|x| e(&x))?;
    Ok(c)
}

/// A whole figure with a caption (text, font size) and axis descriptions.
fn captioned<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, plotters::coord::Shift>,
    caption: (impl AsRef<str>, u32),
    (x, y): (std::ops::Range<f64>, std::ops::Range<f64>),
    (x_desc, y_desc): (&str, &str),
    e: &dyn Fn(&dyn std::fmt::Display) -> PlotError,
) -> Result<Chart<'a, DB>, PlotError> {
    let mut c = ChartBuilder::on(area)
        .caption(caption.0.as_ref(), ("sans-serif", caption.1))
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(x, y)
        .map_err(|x| e(&x))?;
    c.configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(|x| e(&x))?;
    Ok(c)
}

/// The legend every figure uses: white box, black border, at `pos`.
fn legend<'a, DB, CT>(
    c: &mut ChartContext<'a, DB, CT>,
    pos: SeriesLabelPosition,
    font: u32,
    e: &dyn Fn(&dyn std::fmt::Display) -> PlotError,
) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    CT: plotters::coord::CoordTranslate,
{
    c.configure_series_labels()
        .position(pos)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", font))
        .draw()
        .map_err(|x| e(&x))
}

/// What a trace panel draws of a bag: (time s, value) points.
type Trace = fn(&BagData) -> Vec<(f64, f64)>;

/// One panel per series (title, y description, what to draw), each with a
/// line per run of `traces` (label, bag) and a legend.
fn trace_panels<DB: DrawingBackend>(
    panels: &[DrawingArea<DB, plotters::coord::Shift>],
    series: &[(&str, &str, Trace)],
    traces: &[(String, BagData)],
    e: &dyn Fn(&dyn std::fmt::Display) -> PlotError,
) -> Result<(), PlotError> {
    for (panel, (title, y_desc, get)) in panels.iter().zip(series) {
        let data: Vec<(String, Vec<(f64, f64)>)> =
            traces.iter().map(|(l, b)| (l.clone(), get(b))).collect();
        let (t0, t1) = range(data.iter().flat_map(|d| d.1.iter().map(|p| p.0)), false);
        let (y0, y1) = range(data.iter().flat_map(|d| d.1.iter().map(|p| p.1)), true);
        let mut c = captioned(
            panel,
            (*title, 18),
            (t0..t1.max(t0 + 1e-6), y0..y1.max(y0 + 1e-6)),
            ("time (s)", y_desc),
            e,
        )?;
        for (i, (label, pts)) in data.into_iter().enumerate() {
            let colour = Palette99::pick(i).to_rgba();
            c.draw_series(LineSeries::new(pts, colour.stroke_width(2)))
                .map_err(|x| e(&x))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        if !traces.is_empty() {
            legend(&mut c, SeriesLabelPosition::UpperRight, 13, e)?;
        }
    }
    Ok(())
}

fn range(v: impl Iterator<Item = f64>, pad_zero: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v.filter(|x| x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if pad_zero {
        lo = lo.min(0.0);
        hi = hi.max(0.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-9);
    (lo - pad, hi + pad)
}

/// Force on the head, arm compression and bus vertical velocity against time.
/// `threshold_n` draws the spring's engage threshold on the force panel;
/// `peak` (time s, force N), the run's peak force taken at every step,
/// which the bag's samples (at the output rate) can miss when it is short.
pub fn touchdown(
    data: &BagData,
    title: &str,
    threshold_n: Option<f64>,
    peak: Option<(f64, f64)>,
    out: &Path,
) -> Result<(), PlotError> {
    fonts();
    let e = perr(out);
    let root = BitMapBackend::new(out, (1100, 1000)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = root.titled(title, ("sans-serif", 26)).map_err(|x| e(&x))?;
    let panels = root.split_evenly((3, 1));
    let t_all = data
        .wrench
        .iter()
        .map(|p| p.0)
        .chain(data.arm.iter().map(|p| p.t))
        .chain(data.odom.iter().map(|p| p.0));
    let (t0, t1) = range(t_all, false);

    // force
    let mut fy = range(data.wrench.iter().map(|p| p.1), true);
    if let Some(th) = threshold_n {
        fy.1 = fy.1.max(th * 1.1);
    }
    if let Some((_, f)) = peak.filter(|p| p.0.is_finite() && p.1.is_finite()) {
        fy.1 = fy.1.max(f * 1.08);
    }
    let mut c = time_panel(&panels[0], t0..t1, fy.0..fy.1, "force on head (N)", &e)?;
    // width 1: plotters joins wide polylines with miters, which spike at impulses
    c.draw_series(LineSeries::new(
        data.wrench.iter().map(|p| (p.0, p.1)),
        BLUE.stroke_width(1),
    ))
    .map_err(|x| e(&x))?
    .label("regolith force (/tag/wrench)")
    .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    if let Some(th) = threshold_n {
        c.draw_series(LineSeries::new([(t0, th), (t1, th)], RED.stroke_width(1)))
            .map_err(|x| e(&x))?
            .label(format!("spring threshold {th} N"))
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED));
    }
    if let Some((tp, fp)) = peak.filter(|p| p.0.is_finite() && p.1.is_finite() && p.1 > 0.0) {
        c.draw_series([Cross::new((tp, fp), 5, BLACK.stroke_width(2))])
            .map_err(|x| e(&x))?
            .label(format!("peak {fp:.1} N at {tp:.3} s (every step)"))
            .legend(|(x, y)| Cross::new((x + 10, y), 4, BLACK.stroke_width(2)));
    }
    legend(&mut c, SeriesLabelPosition::MiddleRight, 15, &e)?;

    // compression
    let cy = range(data.arm.iter().map(|p| p.compression_m * 100.0), true);
    let mut c = time_panel(
        &panels[1],
        t0..t1,
        cy.0..cy.1.max(1.0),
        "arm compression (cm)",
        &e,
    )?;
    c.draw_series(LineSeries::new(
        data.arm.iter().map(|p| (p.t, p.compression_m * 100.0)),
        GREEN.stroke_width(2),
    ))
    .map_err(|x| e(&x))?;
    let engaged: Vec<(f64, f64)> = data
        .arm
        .iter()
        .filter(|p| p.engaged)
        .map(|p| (p.t, p.compression_m * 100.0))
        .collect();
    if !engaged.is_empty() {
        c.draw_series(engaged.iter().map(|p| Circle::new(*p, 2, RED.filled())))
            .map_err(|x| e(&x))?
            .label("spring engaged")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, RED.filled()));
        legend(&mut c, SeriesLabelPosition::MiddleRight, 15, &e)?;
    }

    // bus velocity
    let vy = range(data.odom.iter().map(|p| p.2 * 100.0), true);
    let mut c = time_panel(
        &panels[2],
        t0..t1,
        vy.0..vy.1,
        "bus vertical velocity (cm/s)",
        &e,
    )?;
    c.draw_series(LineSeries::new(
        data.odom.iter().map(|p| (p.0, p.2 * 100.0)),
        BLACK.stroke_width(2),
    ))
    .map_err(|x| e(&x))?;
    c.draw_series(LineSeries::new([(t0, 0.0), (t1, 0.0)], BLACK.mix(0.3)))
        .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// Predicted or simulated depth against the experiment, per source, with the
/// 1:1 line (the study's Fig. 1). Glass beads filled, dry sand hollow.
pub fn lab_comparison(p: &[CasePrediction], out: &Path) -> Result<(), PlotError> {
    fonts();
    let e = perr(out);
    let root = BitMapBackend::new(out, (900, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let mm = |v: f64| v * 1000.0;
    let hi = p
        .iter()
        .flat_map(|c| {
            [
                c.u2003,
                c.kd2013,
                c.case.pkdgrav,
                c.case.gdci,
                c.case.experiment,
            ]
        })
        .fold(0.0, f64::max);
    let hi = mm(hi) * 1.08;
    let mut c = captioned(
        &root,
        ("Lab impacts at 1 g: depth against experiment", 24),
        (0.0..hi, 0.0..hi),
        ("experimental depth (mm)", "model depth (mm)"),
        &e,
    )?;
    c.draw_series(LineSeries::new([(0.0, 0.0), (hi, hi)], BLACK.mix(0.5)))
        .map_err(|x| e(&x))?
        .label("1:1")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.mix(0.5)));
    type Pick = fn(&CasePrediction) -> f64;
    let sources: [(&str, Pick, RGBColor); 4] = [
        ("U2003", |c| c.u2003, RGBColor(31, 119, 180)),
        ("KD2013 (L = D)", |c| c.kd2013, RGBColor(255, 127, 14)),
        ("PKDGRAV", |c| c.case.pkdgrav, RGBColor(44, 160, 44)),
        ("GDC-I", |c| c.case.gdci, RGBColor(214, 39, 40)),
    ];
    for (name, pick, col) in sources {
        let pts: Vec<(f64, f64, bool)> = p
            .iter()
            .map(|c| {
                (
                    mm(c.case.experiment),
                    mm(pick(c)),
                    c.case.target == "glass_beads",
                )
            })
            .collect();
        c.draw_series(pts.iter().map(|&(x, y, glass)| {
            let style = if glass {
                col.filled()
            } else {
                col.stroke_width(2)
            };
            Circle::new((x, y), 6, style)
        }))
        .map_err(|x| e(&x))?
        .label(name)
        .legend(move |(x, y)| Circle::new((x + 10, y), 6, col.filled()));
    }
    legend(&mut c, SeriesLabelPosition::UpperLeft, 16, &e)?;
    root.draw(&Text::new(
        "filled: glass beads, hollow: dry sand",
        (560, 740),
        ("sans-serif", 16),
    ))
    .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// The colour of the posterior's bands and histograms in `twin replay`'s figure.
const REPLAY_BAND: RGBColor = RGBColor(120, 160, 230);

/// `twin replay`'s figure: on the left each fitted channel, data (dots)
/// against the posterior predictive (median line, 90% band); on the right a
/// corner plot of (P, phi, log10 sigma_c, D): histograms on the diagonal,
/// posterior samples below it.
pub fn replay(
    post: &crate::invert::Posterior,
    pred: &[crate::invert::Predictive],
    title: &str,
    out: &Path,
) -> Result<(), PlotError> {
    fonts();
    let e = perr(out);
    let root = BitMapBackend::new(out, (1800, 1000)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = root.titled(title, ("sans-serif", 24)).map_err(|x| e(&x))?;
    let (left, right) = root.split_horizontally(900);
    let panels = left.split_evenly((pred.len().max(1), 1));
    for (p, area) in pred.iter().zip(panels.iter()) {
        // one legend, on the first panel, where the curve leaves room
        replay_channel(area, p, std::ptr::eq(p, &pred[0]), &e)?;
    }

    // corner plot
    let cols = corner_columns(post);
    let ranges: Vec<(f64, f64)> = cols
        .iter()
        .map(|c| range(c.1.iter().copied(), false))
        .collect();
    let cells = right.margin(10, 10, 10, 10).split_evenly((4, 4));
    let stride = (post.points.len() / 1500).max(1);
    for i in 0..4 {
        for j in 0..4 {
            let area = &cells[i * 4 + j];
            if j > i {
                continue;
            }
            corner_cell(area, &cols, &ranges, (i, j), stride, &e)?;
        }
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// `twin replay --every`'s figure: for D, sigma_c, P and phi, each tick's
/// median and 5-95% interval from the data up to that time (hollow where it
/// did not converge), and the final estimate on all the data as a band.
pub fn replay_progressive(
    ticks: &[crate::invert::progressive::Tick],
    fin: &crate::invert::Posterior,
    title: &str,
    out: &Path,
) -> Result<(), PlotError> {
    use crate::invert::{Estimate, Posterior};
    fonts();
    let e = perr(out);
    let root = BitMapBackend::new(out, (1400, 1000)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(|x| e(&x))?;
    let panels = root.split_evenly((2, 2));
    type Pick = fn(&Posterior) -> Estimate;
    let quantities: [(&str, &str, Pick); 4] = [
        ("drag product D = tan(phi) P rho_g", "kg/m^3", |p| {
            p.drag_product_kg_m3
        }),
        ("cohesion sigma_c", "Pa", |p| p.cohesion_pa),
        ("packing fraction P", "", |p| p.packing_fraction),
        ("friction angle phi", "deg", |p| p.friction_angle_deg),
    ];
    let done: Vec<(f64, &Posterior)> = ticks
        .iter()
        .filter_map(|t| t.result.as_ref().ok().map(|p| (t.until, p)))
        .collect();
    let t_all = ticks.iter().map(|t| t.until);
    let (t0, t1) = range(t_all, false);
    for (area, (name, unit, pick)) in panels.iter().zip(quantities) {
        let f = pick(fin);
        let ys = done
            .iter()
            .flat_map(|(_, p)| [pick(p).lo, pick(p).hi])
            .chain([f.lo, f.hi]);
        let (y0, y1) = range(ys, false);
        let mut c = captioned(
            area,
            (name, 18),
            (t0..t1.max(t0 + 1e-6), y0..y1.max(y0 + 1e-9)),
            ("data up to (s, bag time)", unit),
            &e,
        )?;
        c.draw_series(std::iter::once(Rectangle::new(
            [(t0, f.lo), (t1, f.hi)],
            REPLAY_BAND.mix(0.35).filled(),
        )))
        .map_err(|x| e(&x))?
        .label("final (all data), 90%")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], REPLAY_BAND.filled()));
        c.draw_series(done.iter().map(|(t, p)| {
            let q = pick(p);
            PathElement::new([(*t, q.lo), (*t, q.hi)], BLACK.stroke_width(2))
        }))
        .map_err(|x| e(&x))?
        .label("tick: median, 90%")
        .legend(|(x, y)| {
            PathElement::new([(x + 10, y - 6), (x + 10, y + 6)], BLACK.stroke_width(2))
        });
        c.draw_series(done.iter().map(|(t, p)| {
            let style = if p.diagnostics.converged {
                RED.filled()
            } else {
                RED.stroke_width(2)
            };
            Circle::new((*t, pick(p).median), 5, style)
        }))
        .map_err(|x| e(&x))?;
        legend(&mut c, SeriesLabelPosition::UpperRight, 13, &e)?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// One channel's panel of `twin replay`'s figure: data (dots) against the
/// posterior predictive (median line, 90% band), with the legend when
/// `with_legend`.
fn replay_channel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    p: &crate::invert::Predictive,
    with_legend: bool,
    e: &dyn Fn(&dyn std::fmt::Display) -> PlotError,
) -> Result<(), PlotError> {
    use crate::invert::data::Channel;
    let band = REPLAY_BAND;
    let (scale, label) = match p.kind {
        Channel::Velocity => (100.0, "bus velocity (cm/s)".to_string()),
        Channel::Accel => (
            1000.0,
            format!(
                "IMU specific force (mm/s^2, offset {:.2} removed)",
                p.offset * 1000.0
            ),
        ),
        Channel::Compression => (100.0, "arm compression (cm)".to_string()),
        Channel::Force => (1.0, "force on head (N)".to_string()),
    };
    let label = match p.ppc {
        Some(v) => format!("{label}; predictive check p = {v:.2}"),
        None => label,
    };
    let (t0, t1) = range(p.t.iter().copied(), false);
    let ys = p.data.iter().chain(&p.lo).chain(&p.hi).map(|v| v * scale);
    let (y0, y1) = range(ys, false);
    let mut c = ChartBuilder::on(area)
        .margin(10)
        .x_label_area_size(32)
        .y_label_area_size(64)
        .caption(&label, ("sans-serif", 16))
        .build_cartesian_2d(t0..t1, y0..y1)
        .map_err(|x| e(&x))?;
    c.configure_mesh()
        .x_desc("time (s)")
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|x| e(&x))?;
    c.draw_series(
        p.t.iter()
            .zip(&p.data)
            .map(|(t, y)| Circle::new((*t, y * scale), 1, BLACK.mix(0.45).filled())),
    )
    .map_err(|x| e(&x))?
    .label("data")
    .legend(|(x, y)| Circle::new((x + 10, y), 3, BLACK.filled()));
    let poly: Vec<(f64, f64)> =
        p.t.iter()
            .zip(&p.hi)
            .map(|(t, v)| (*t, v * scale))
            .chain(p.t.iter().zip(&p.lo).rev().map(|(t, v)| (*t, v * scale)))
            .collect();
    c.draw_series(std::iter::once(Polygon::new(poly, band.mix(0.5).filled())))
        .map_err(|x| e(&x))?
        .label("posterior predictive 90%")
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], band.filled()));
    c.draw_series(LineSeries::new(
        p.t.iter().zip(&p.median).map(|(t, v)| (*t, v * scale)),
        RED.stroke_width(1),
    ))
    .map_err(|x| e(&x))?
    .label("posterior predictive median")
    .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED));
    if with_legend {
        legend(&mut c, SeriesLabelPosition::LowerRight, 13, e)?;
    }
    Ok(())
}

/// The corner plot's columns, name and posterior samples: P, phi (deg),
/// log10 sigma_c (Pa; sigma_c raised to half its 5% quantile, at least
/// 0.5 mPa, so zero shows) and D (kg/m^3).
fn corner_columns(post: &crate::invert::Posterior) -> [(String, Vec<f64>); 4] {
    let floor = post.cohesion_pa.lo.max(1e-3) * 0.5;
    [
        (
            "P".into(),
            post.points.iter().map(|q| q.theta.packing).collect(),
        ),
        (
            "phi (deg)".into(),
            post.points.iter().map(|q| q.theta.friction_deg).collect(),
        ),
        (
            "log10 sigma_c (Pa)".into(),
            post.points
                .iter()
                .map(|q| q.theta.cohesion_pa.max(floor).log10())
                .collect(),
        ),
        (
            "D = tan(phi) P rho_g (kg/m^3)".into(),
            post.points.iter().map(|q| q.drag_product).collect(),
        ),
    ]
}

/// Cell (row i, column j <= i) of the corner plot: the histogram of column
/// j on the diagonal, else every `stride`-th sample of column j against
/// column i.
fn corner_cell(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    cols: &[(String, Vec<f64>); 4],
    ranges: &[(f64, f64)],
    (i, j): (usize, usize),
    stride: usize,
    e: &dyn Fn(&dyn std::fmt::Display) -> PlotError,
) -> Result<(), PlotError> {
    let band = REPLAY_BAND;
    let (x0, x1) = ranges[j];
    if i == j {
        let bins = 30;
        let w = (x1 - x0) / bins as f64;
        let mut h = vec![0u32; bins];
        for v in &cols[j].1 {
            let k = (((v - x0) / w) as usize).min(bins - 1);
            h[k] += 1;
        }
        let top = *h.iter().max().unwrap_or(&1) as f64 * 1.1;
        let mut c = ChartBuilder::on(area)
            .margin(4)
            .x_label_area_size(if i == 3 { 36 } else { 18 })
            .y_label_area_size(10)
            .caption(&cols[j].0, ("sans-serif", 13))
            .build_cartesian_2d(x0..x1, 0.0..top)
            .map_err(|x| e(&x))?;
        c.configure_mesh()
            .disable_y_mesh()
            .y_labels(0)
            .x_labels(4)
            .label_style(("sans-serif", 11))
            .draw()
            .map_err(|x| e(&x))?;
        c.draw_series(h.iter().enumerate().map(|(k, n)| {
            let a = x0 + k as f64 * w;
            Rectangle::new([(a, 0.0), (a + w, *n as f64)], band.filled())
        }))
        .map_err(|x| e(&x))?;
    } else {
        let (y0, y1) = ranges[i];
        let mut c = ChartBuilder::on(area)
            .margin(4)
            .x_label_area_size(if i == 3 { 36 } else { 18 })
            .y_label_area_size(if j == 0 { 44 } else { 10 })
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|x| e(&x))?;
        c.configure_mesh()
            .x_labels(4)
            .y_labels(if j == 0 { 4 } else { 0 })
            .label_style(("sans-serif", 11))
            .draw()
            .map_err(|x| e(&x))?;
        c.draw_series(
            cols[j]
                .1
                .iter()
                .zip(&cols[i].1)
                .step_by(stride)
                .map(|(x, y)| Circle::new((*x, *y), 1, BLUE.mix(0.35).filled())),
        )
        .map_err(|x| e(&x))?;
    }
    Ok(())
}

/// `twin calibrate repose`'s figure of one pile: the free surface h(r) of
/// every sector (highest grain top per radial bin; fitted bins dark), each
/// sector's fitted line, and the reference angle through the fitted bins.
pub fn repose_pile(
    r: &crate::regolith::repose::Repose,
    reference_deg: Option<f64>,
    out: &Path,
) -> Result<(), PlotError> {
    fonts();
    let e = perr(out);
    let root = BitMapBackend::new(out, (1000, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let s = &r.slope;
    let (_, xmax) = range(s.surface.iter().map(|p| p.r), true);
    let (_, ymax) = range(s.surface.iter().map(|p| p.h), true);
    let xmax = xmax.min(1.3 * r.pile_radius.max(0.05));
    let caption = match reference_deg {
        Some(p) => format!(
            "Angle of repose {:.1} +- {:.1} deg (study {p:.1}), beta {}, mu_s {}",
            s.phi_deg, s.phi_sd_deg, r.setup.grains.beta, r.setup.grains.mu_s
        ),
        None => format!(
            "Angle of repose {:.1} +- {:.1} deg, beta {}, mu_s {}",
            s.phi_deg, s.phi_sd_deg, r.setup.grains.beta, r.setup.grains.mu_s
        ),
    };
    let mut c = captioned(
        &root,
        (caption, 22),
        (0.0..xmax, 0.0..ymax),
        ("distance from the axis r (m)", "surface height h (m)"),
        &e,
    )?;
    let blue = RGBColor(31, 119, 180);
    c.draw_series(
        s.surface
            .iter()
            .filter(|p| p.r <= xmax)
            .map(|p| Circle::new((p.r, p.h), 3, BLACK.mix(0.25).filled())),
    )
    .map_err(|x| e(&x))?
    .label("highest grain top per bin")
    .legend(|(x, y)| Circle::new((x + 10, y), 3, BLACK.mix(0.25).filled()));
    c.draw_series(
        s.surface
            .iter()
            .filter(|p| p.fitted)
            .map(|p| Circle::new((p.r, p.h), 3, blue.filled())),
    )
    .map_err(|x| e(&x))?
    .label("fitted (25-75% of the peak)")
    .legend(move |(x, y)| Circle::new((x + 10, y), 3, blue.filled()));
    let red = RGBColor(214, 39, 40);
    for (k, f) in s.sectors.iter().enumerate() {
        let t = f.phi_deg.to_radians().tan();
        let line = LineSeries::new(
            [
                (f.r_from, f.intercept - t * f.r_from),
                (f.r_to, f.intercept - t * f.r_to),
            ],
            red.stroke_width(2),
        );
        let d = c.draw_series(line).map_err(|x| e(&x))?;
        if k == 0 {
            d.label("sector fits")
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], red.stroke_width(2)));
        }
    }
    if let Some(p) = reference_deg {
        let pts: Vec<&crate::regolith::repose::SurfacePoint> =
            s.surface.iter().filter(|p| p.fitted).collect();
        if !pts.is_empty() {
            let n = pts.len() as f64;
            let (mr, mh) = (
                pts.iter().map(|p| p.r).sum::<f64>() / n,
                pts.iter().map(|p| p.h).sum::<f64>() / n,
            );
            let t = p.to_radians().tan();
            let (r0, r1) = (mr - mh / t * 0.9, mr + mh / t * 0.9);
            c.draw_series(LineSeries::new(
                [
                    (r0.max(0.0), mh - t * (r0.max(0.0) - mr)),
                    (r1, mh - t * (r1 - mr)),
                ],
                BLACK.stroke_width(2),
            ))
            .map_err(|x| e(&x))?
            .label(format!("study phi {p:.1} deg"))
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        }
    }
    legend(&mut c, SeriesLabelPosition::UpperRight, 16, &e)?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// Measured against reference angle of repose for table rows
/// `(row, reference, measured, sd)`, degrees, with the 1:1 line and +-2 deg.
pub fn repose_table(rows: &[(usize, f64, f64, f64)], out: &Path) -> Result<(), PlotError> {
    fonts();
    let e = perr(out);
    let root = BitMapBackend::new(out, (800, 760)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let lo = rows
        .iter()
        .flat_map(|r| [r.1, r.2 - r.3])
        .fold(f64::INFINITY, f64::min)
        .min(15.0)
        - 2.0;
    let hi = rows
        .iter()
        .flat_map(|r| [r.1, r.2 + r.3])
        .fold(f64::NEG_INFINITY, f64::max)
        .max(40.0)
        + 2.0;
    let mut c = captioned(
        &root,
        ("Angle of repose: twin against the study", 24),
        (lo..hi, lo..hi),
        (
            "study phi (deg), friction-calibration.csv",
            "measured phi (deg), mean +- sd over sectors",
        ),
        &e,
    )?;
    c.draw_series(LineSeries::new([(lo, lo), (hi, hi)], BLACK.mix(0.6)))
        .map_err(|x| e(&x))?
        .label("1:1")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.mix(0.6)));
    for d in [-2.0, 2.0] {
        c.draw_series(LineSeries::new(
            [(lo, lo + d), (hi, hi + d)],
            BLACK.mix(0.25),
        ))
        .map_err(|x| e(&x))?;
    }
    let blue = RGBColor(31, 119, 180);
    c.draw_series(
        rows.iter().map(|&(_, x, y, sd)| {
            PathElement::new([(x, y - sd), (x, y + sd)], blue.stroke_width(2))
        }),
    )
    .map_err(|x| e(&x))?;
    c.draw_series(
        rows.iter()
            .map(|&(_, x, y, _)| Circle::new((x, y), 6, blue.filled())),
    )
    .map_err(|x| e(&x))?
    .label("table rows (thin lines: +-2 deg)")
    .legend(move |(x, y)| Circle::new((x + 10, y), 6, blue.filled()));
    c.draw_series(rows.iter().map(|&(row, x, y, _)| {
        Text::new(format!("{row}"), (x + 0.4, y + 0.4), ("sans-serif", 14))
    }))
    .map_err(|x| e(&x))?;
    legend(&mut c, SeriesLabelPosition::UpperLeft, 16, &e)?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// `twin calibrate cohesion`'s figure: the tensile tests, stress on the
/// sample (tension over its cross-section) against the top clamp's rise,
/// one curve per test, each with its sigma_c / pi (Rumpf) as a dashed level.
pub fn tensile(
    tests: &[(String, Vec<(f64, f64)>, f64)],
    title: &str,
    out: &Path,
) -> Result<(), PlotError> {
    fonts();
    let e = perr(out);
    let root = BitMapBackend::new(out, (900, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let (x0, x1) = range(
        tests.iter().flat_map(|t| t.1.iter().map(|p| p.0 * 1e9)),
        true,
    );
    let (y0, y1) = range(
        tests
            .iter()
            .flat_map(|t| t.1.iter().map(|p| p.1).chain([t.2])),
        true,
    );
    let mut c = captioned(
        &root,
        (title, 22),
        (x0..x1.max(x0 + 1e-6), y0..(y1 * 1.08).max(y0 + 1e-6)),
        ("rise of the top clamp (nm)", "tension / cross-section (Pa)"),
        &e,
    )?;
    for (i, (name, trace, rumpf)) in tests.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        c.draw_series(LineSeries::new(
            trace.iter().map(|p| (p.0 * 1e9, p.1)),
            colour.stroke_width(2),
        ))
        .map_err(|x| e(&x))?
        .label(name.clone())
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2)));
        let dashes = (0..40).filter(|k| k % 2 == 0).map(|k| {
            let a = x0 + (x1 - x0) * k as f64 / 40.0;
            let b = x0 + (x1 - x0) * (k + 1) as f64 / 40.0;
            PathElement::new([(a, *rumpf), (b, *rumpf)], colour.mix(0.6))
        });
        c.draw_series(dashes).map_err(|x| e(&x))?;
    }
    legend(&mut c, SeriesLabelPosition::UpperRight, 14, &e)?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// Several runs together (a `twin sweep`), from their bags: force on the
/// head, arm compression and bus vertical velocity against time, one
/// colour per run.
pub fn sweep(
    runs: &[(String, crate::record::BagData)],
    title: &str,
    threshold_n: Option<f64>,
    out: &Path,
) -> Result<(), PlotError> {
    fonts();
    let e = perr(out);
    let root = BitMapBackend::new(out, (1100, 1000)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = root.titled(title, ("sans-serif", 26)).map_err(|x| e(&x))?;
    let panels = root.split_evenly((3, 1));
    // (t, value) per run per quantity
    let series = |k: usize, d: &crate::record::BagData| -> Vec<(f64, f64)> {
        match k {
            0 => d.wrench.clone(),
            1 => d
                .arm
                .iter()
                .map(|a| (a.t, a.compression_m * 100.0))
                .collect(),
            _ => d.odom.iter().map(|o| (o.0, o.2)).collect(),
        }
    };
    let labels = [
        "force on head (N)",
        "arm compression (cm)",
        "bus vertical velocity (m/s)",
    ];
    let all: Vec<[Vec<(f64, f64)>; 3]> = runs
        .iter()
        .map(|r| [series(0, &r.1), series(1, &r.1), series(2, &r.1)])
        .collect();
    let (t0, t1) = range(
        all.iter().flat_map(|q| q.iter().flatten().map(|p| p.0)),
        false,
    );
    for (k, label) in labels.iter().enumerate() {
        let mut y = range(all.iter().flat_map(|q| q[k].iter().map(|p| p.1)), k != 2);
        if y.1 - y.0 < 1e-9 {
            // a flat quantity (an arm that never compressed)
            y.1 = y.0 + 1.0;
        }
        if k == 0 {
            if let Some(th) = threshold_n {
                y.1 = y.1.max(th * 1.1);
            }
        }
        let mut c = time_panel(&panels[k], t0..t1, y.0..y.1.max(y.0 + 1e-6), label, &e)?;
        for (i, (name, _)) in runs.iter().enumerate() {
            let colour = Palette99::pick(i).to_rgba();
            c.draw_series(LineSeries::new(
                all[i][k].iter().copied(),
                colour.stroke_width(1),
            ))
            .map_err(|x| e(&x))?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2)));
        }
        if k == 0 {
            if let Some(th) = threshold_n {
                c.draw_series(LineSeries::new([(t0, th), (t1, th)], RED.mix(0.5)))
                    .map_err(|x| e(&x))?;
            }
            legend(&mut c, SeriesLabelPosition::MiddleRight, 14, &e)?;
        }
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// `twin bed info`'s figure: packing fraction by layer (left) and the
/// grain-radius histogram (right).
pub fn bed(
    layers: &[(f64, f64)],
    hist: &[(f64, f64, usize)],
    title: &str,
    out: &Path,
) -> Result<(), PlotError> {
    fonts();
    let e = perr(out);
    let root = BitMapBackend::new(out, (1000, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let (left, right) = root.split_horizontally(500);
    let ztop = layers.iter().map(|l| l.0).fold(0.0, f64::max) * 1.05 + 1e-3;
    let mut c = ChartBuilder::on(&left)
        .caption(format!("packing by layer: {title}"), ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..0.8, 0.0..ztop)
        .map_err(|x| e(&x))?;
    c.configure_mesh()
        .x_desc("packing fraction")
        .y_desc("z (m)")
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|x| e(&x))?;
    c.draw_series(LineSeries::new(
        layers.iter().map(|&(z, p)| (p, z)),
        RGBColor(31, 119, 180).stroke_width(2),
    ))
    .map_err(|x| e(&x))?;
    c.draw_series(
        layers
            .iter()
            .map(|&(z, p)| Circle::new((p, z), 3, RGBColor(31, 119, 180).filled())),
    )
    .map_err(|x| e(&x))?;
    let (rlo, rhi) = (
        hist.first().map(|h| h.0 * 1e3).unwrap_or(0.0),
        hist.last().map(|h| h.1 * 1e3).unwrap_or(1.0),
    );
    let rhi = if rhi > rlo { rhi } else { rlo + 1.0 };
    let most = hist.iter().map(|h| h.2).max().unwrap_or(1).max(1) as f64 * 1.08;
    let mut c = ChartBuilder::on(&right)
        .caption("grain radii", ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(rlo..rhi, 0.0..most)
        .map_err(|x| e(&x))?;
    c.configure_mesh()
        .x_desc("radius (mm)")
        .y_desc("grains")
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|x| e(&x))?;
    c.draw_series(hist.iter().map(|&(lo, hi, n)| {
        let hi = if hi > lo { hi } else { lo + 1e-3 };
        Rectangle::new(
            [(lo * 1e3, 0.0), (hi * 1e3, n as f64)],
            RGBColor(44, 160, 44).mix(0.7).filled(),
        )
    }))
    .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// `twin study packing`'s figure. Left: peak force against head speed for
/// each speed series, with the two laws fitted to it with an intercept
/// (F0 + c U^(4/3) solid, F0 + c U^2 dashed). Right: peak force against P at
/// 0.1 m/s, one colour per (grain density, phi), with law 4 at the K
/// fitted over all runs (n = 4/3).
pub fn study_packing(
    points: &[crate::study::DragPoint],
    fits: &[crate::study::Fit],
    area: f64,
    out: &Path,
) -> Result<(), PlotError> {
    fonts();
    let e = perr(out);
    let root = BitMapBackend::new(out, (1300, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = root
        .titled(
            "Packing campaign: peak force on the TAGSAM head in porous beds (zero g)",
            ("sans-serif", 22),
        )
        .map_err(|x| e(&x))?;
    let (left, right) = root.split_horizontally(650);
    packing_speed_series(&left, points, fits, &e)?;
    packing_at_speed(&right, points, fits, area, &e)?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// The packing campaign's left panel: peak force against head speed for
/// each bed (P, rho_g, phi) run at 3 speeds or more, with the fitted
/// F0 + c U^(4/3) (solid) and F0 + c U^2 (dashed).
fn packing_speed_series(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    points: &[crate::study::DragPoint],
    fits: &[crate::study::Fit],
    e: &dyn Fn(&dyn std::fmt::Display) -> PlotError,
) -> Result<(), PlotError> {
    use crate::study::DragPoint;
    let key = |p: &DragPoint| (p.packing, p.grain_density, p.mu);
    let mut groups: Vec<(f64, f64, f64)> = vec![];
    for p in points {
        if !groups.contains(&key(p)) {
            groups.push(key(p));
        }
    }
    let label = |(p, rho, mu): (f64, f64, f64)| {
        format!(
            "P {p:.2}, {:.1} g/cc, phi {:.0}",
            rho / 1000.0,
            mu.atan().to_degrees()
        )
    };
    let series: Vec<(f64, f64, f64)> = groups
        .iter()
        .copied()
        .filter(|g| {
            let mut u: Vec<f64> = points
                .iter()
                .filter(|p| key(p) == *g)
                .map(|p| p.speed)
                .collect();
            u.sort_by(|a, b| a.total_cmp(b));
            u.dedup();
            u.len() >= 3
        })
        .collect();
    let in_series = |p: &&DragPoint| series.contains(&key(p));
    let umax = points.iter().map(|p| p.speed).fold(0.0, f64::max) * 1.05 + 1e-3;
    let fmax = points
        .iter()
        .filter(in_series)
        .map(|p| p.peak_force)
        .fold(1.0, f64::max)
        * 1.1;
    let mut c = captioned(
        area,
        ("speed series", 18),
        (0.0..umax, 0.0..fmax),
        ("head speed U (m/s)", "peak force (N)"),
        &e,
    )?;
    for (i, g) in series.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        let pts: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| key(p) == *g)
            .map(|p| (p.speed, p.peak_force))
            .collect();
        c.draw_series(pts.iter().map(|&xy| Circle::new(xy, 5, colour.filled())))
            .map_err(|x| e(&x))?
            .label(label(*g))
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, colour.filled()));
        let over = format!(
            "P {:.2}, rho_g {:.0} kg/m^3, phi {:.1} deg: speed series",
            g.0,
            g.1,
            g.2.atan().to_degrees()
        );
        for (law, exp, dashed) in [
            ("F = F0 + c U^(4/3)", 4.0 / 3.0, false),
            ("F = F0 + c U^2", 2.0, true),
        ] {
            let Some(fit) = fits.iter().find(|f| f.over == over && f.law == law) else {
                continue;
            };
            let f0 = fit.constants["F0_n"].as_f64().unwrap_or(0.0);
            let cc = fit.constants["c"].as_f64().unwrap_or(0.0);
            let curve: Vec<(f64, f64)> = (0..=60)
                .map(|k| {
                    let u = umax * k as f64 / 60.0;
                    (u, f0 + cc * u.powf(exp))
                })
                .collect();
            if dashed {
                c.draw_series(DashedLineSeries::new(curve, 6, 4, colour.stroke_width(1)))
                    .map_err(|x| e(&x))?;
            } else {
                c.draw_series(LineSeries::new(curve, colour.stroke_width(2)))
                    .map_err(|x| e(&x))?;
            }
        }
    }
    if !series.is_empty() {
        legend(&mut c, SeriesLabelPosition::UpperLeft, 14, e)?;
    }
    Ok(())
}

/// The packing campaign's right panel: peak force against P at 0.1 m/s per
/// (rho_g, phi), with law 4 at the fitted K for a head of `area` m^2.
fn packing_at_speed(
    plot_area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    points: &[crate::study::DragPoint],
    fits: &[crate::study::Fit],
    area: f64,
    e: &dyn Fn(&dyn std::fmt::Display) -> PlotError,
) -> Result<(), PlotError> {
    use crate::study::DragPoint;
    let at = |p: &&DragPoint| (p.speed - 0.1).abs() < 1e-9;
    let fmax = points
        .iter()
        .filter(at)
        .map(|p| p.peak_force)
        .fold(1.0, f64::max)
        * 1.15;
    let mut c = captioned(
        plot_area,
        ("at 0.1 m/s; lines: law 4 at the fitted K", 18),
        (0.1..0.45, 0.0..fmax),
        ("packing fraction P", "peak force (N)"),
        &e,
    )?;
    let k43 = fits
        .iter()
        .find(|f| f.over == "all runs" && f.law.contains("U^(4/3) (law 4, K fitted"))
        .and_then(|f| f.constants["K"].as_f64());
    let mut sets: Vec<(f64, f64)> = vec![];
    for p in points.iter().filter(at) {
        if !sets.contains(&(p.grain_density, p.mu)) {
            sets.push((p.grain_density, p.mu));
        }
    }
    for (i, &(rho, mu)) in sets.iter().enumerate() {
        let colour = Palette99::pick(i + 5).to_rgba();
        let mut pts: Vec<(f64, f64)> = points
            .iter()
            .filter(at)
            .filter(|p| (p.grain_density, p.mu) == (rho, mu))
            .map(|p| (p.packing, p.peak_force))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        c.draw_series(pts.iter().map(|&xy| Circle::new(xy, 5, colour.filled())))
            .map_err(|x| e(&x))?
            .label(format!(
                "{:.1} g/cc, phi {:.0} deg",
                rho / 1000.0,
                mu.atan().to_degrees()
            ))
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, colour.filled()));
        if let Some(k) = k43 {
            let line = [0.1, 0.45].map(|p| (p, k * mu * p * rho * area * 0.1f64.powf(4.0 / 3.0)));
            c.draw_series(LineSeries::new(line, colour.stroke_width(1)))
                .map_err(|x| e(&x))?;
        }
    }
    if !sets.is_empty() {
        legend(&mut c, SeriesLabelPosition::UpperLeft, 14, e)?;
    }
    Ok(())
}

/// `twin study friction`'s figure (the study's Fig. 5 form). Top: peak
/// force against phi with the power law fitted over phi >= 28 deg, and the
/// depth 1 s after contact against phi. Middle and bottom: the force on the
/// head, the arm compression and the bus velocity against time for the
/// runs in `traces` (label, bag).
pub fn study_friction(
    points: &[crate::study::FrictionPoint],
    fit: Option<&crate::study::Fit>,
    traces: &[(String, BagData)],
    same_phi: &[(String, BagData)],
    out: &Path,
) -> Result<(), PlotError> {
    fonts();
    let e = perr(out);
    let rows = if same_phi.is_empty() { 3 } else { 4 };
    let root = BitMapBackend::new(out, (1300, 400 * rows as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = root
        .titled(
            "Friction campaign: TAGSAM touchdown on the settled bed against the bulk friction angle",
            ("sans-serif", 22),
        )
        .map_err(|x| e(&x))?;
    let panels = root.split_evenly((rows, 2));
    let blue = RGBColor(31, 119, 180);
    let (plo, phi) = range(points.iter().map(|p| p.phi_deg), false);
    let fmax = points.iter().map(|p| p.peak_force).fold(1.0, f64::max) * 1.1;
    let mut c = captioned(
        &panels[0],
        ("peak force", 18),
        (plo..phi, 0.0..fmax),
        ("phi (deg, friction-calibration.csv)", "peak force (N)"),
        &e,
    )?;
    let late_s = crate::study::FRICTION_LATE_PEAK_S;
    let late = |p: &&crate::study::FrictionPoint| p.late_peak();
    c.draw_series(
        points
            .iter()
            .filter(|p| !late(p))
            .map(|p| Circle::new((p.phi_deg, p.peak_force), 5, blue.filled())),
    )
    .map_err(|x| e(&x))?
    .label(format!("runs (peak within {late_s} s of contact)"))
    .legend(move |(x, y)| Circle::new((x + 10, y), 5, blue.filled()));
    if points.iter().any(|p| late(&p)) {
        c.draw_series(
            points
                .iter()
                .filter(late)
                .map(|p| Circle::new((p.phi_deg, p.peak_force), 5, blue.stroke_width(2))),
        )
        .map_err(|x| e(&x))?
        .label("runs (peak later: the head ploughing deep)")
        .legend(move |(x, y)| Circle::new((x + 10, y), 5, blue.stroke_width(2)));
    }
    if let Some(f) = fit {
        let (a, k) = (
            f.constants["a"].as_f64().unwrap_or(0.0),
            f.constants["k"].as_f64().unwrap_or(0.0),
        );
        let lo = crate::study::FRICTION_FIT_MIN_PHI_DEG.max(plo);
        let curve: Vec<(f64, f64)> = (0..=40)
            .map(|i| {
                let x = lo + (phi - lo) * i as f64 / 40.0;
                (x, a * x.powf(k))
            })
            .collect();
        c.draw_series(LineSeries::new(curve, RED.stroke_width(2)))
            .map_err(|x| e(&x))?
            .label(format!("{a:.3} phi^{k:.2} (R^2 {:.3})", f.r2))
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED.stroke_width(2)));
    }
    legend(&mut c, SeriesLabelPosition::LowerRight, 14, &e)?;
    let dmax = points
        .iter()
        .filter_map(|p| p.depth_at_1s)
        .fold(0.01, f64::max)
        * 110.0;
    let mut c = captioned(
        &panels[1],
        ("depth 1 s after contact", 18),
        (plo..phi, 0.0..dmax),
        ("phi (deg)", "depth (cm)"),
        &e,
    )?;
    c.draw_series(points.iter().filter_map(|p| {
        p.depth_at_1s
            .map(|d| Circle::new((p.phi_deg, d * 100.0), 5, blue.filled()))
    }))
    .map_err(|x| e(&x))?;
    let series: [(&str, &str, Trace); 3] = [
        ("force on the head", "force (N)", |b| b.wrench.clone()),
        ("arm compression", "compression (cm)", |b| {
            b.arm
                .iter()
                .map(|a| (a.t, a.compression_m * 100.0))
                .collect()
        }),
        ("bus velocity", "bus vz (cm/s)", |b| {
            b.odom.iter().map(|o| (o.0, o.2 * 100.0)).collect()
        }),
    ];
    trace_panels(&panels[2..5], &series, traces, &e)?;
    // the twin's angle of repose for each row against the table's
    let rep: Vec<(f64, f64, f64)> = points
        .iter()
        .filter_map(|p| p.repose.map(|(m, sd)| (p.phi_deg, m, sd)))
        .collect();
    let (lo, hi) = range(rep.iter().flat_map(|r| [r.0, r.1 - r.2, r.1 + r.2]), false);
    let mut c = captioned(
        &panels[5],
        ("angle of repose measured by the twin", 18),
        (lo..hi, lo..hi),
        ("phi, table (deg)", "phi, twin (deg, +- sd over sectors)"),
        &e,
    )?;
    c.draw_series(LineSeries::new([(lo, lo), (hi, hi)], BLACK.mix(0.5)))
        .map_err(|x| e(&x))?;
    c.draw_series(
        rep.iter()
            .map(|&(x, y, sd)| PathElement::new([(x, y - sd), (x, y + sd)], blue.stroke_width(2))),
    )
    .map_err(|x| e(&x))?;
    c.draw_series(
        rep.iter()
            .map(|&(x, y, _)| Circle::new((x, y), 5, blue.filled())),
    )
    .map_err(|x| e(&x))?;
    if !same_phi.is_empty() {
        // two rows of (nearly) the same phi and other grain friction: does
        // phi alone decide the outcome?
        let pair: [(&str, &str, Trace); 2] = [
            (
                "same phi, other grains: force on the head",
                "force (N)",
                |b| b.wrench.clone(),
            ),
            (
                "same phi, other grains: arm compression",
                "compression (cm)",
                |b| {
                    b.arm
                        .iter()
                        .map(|a| (a.t, a.compression_m * 100.0))
                        .collect()
                },
            ),
        ];
        trace_panels(&panels[6..8], &pair, same_phi, &e)?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// The cohesion campaign: max compression, spring-engaged time, max depth
/// and peak force against the bed's grain-grain sigma_c, and the arm compression and
/// force traces of each row.
pub fn study_cohesion(
    points: &[crate::study::CohesionPoint],
    traces: &[(String, BagData)],
    out: &Path,
) -> Result<(), PlotError> {
    fonts();
    let e = perr(out);
    let root = BitMapBackend::new(out, (1300, 1200)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = root
        .titled(
            "Cohesion campaign: TAGSAM touchdown on the cohesive bed against its grain-grain cohesive strength",
            ("sans-serif", 22),
        )
        .map_err(|x| e(&x))?;
    let panels = root.split_evenly((3, 2));
    let blue = RGBColor(31, 119, 180);
    let (slo, shi) = range(points.iter().map(|p| p.sigma_c_pa), true);
    type Of = fn(&crate::study::CohesionPoint) -> f64;
    let scalars: [(&str, &str, Of); 4] = [
        ("max arm compression", "compression (cm)", |p| {
            p.max_compression_m * 100.0
        }),
        ("spring engaged", "time (s)", |p| p.spring_engaged_s),
        ("max depth of the head", "depth (cm)", |p| {
            p.max_depth_m * 100.0
        }),
        ("peak force on the head", "force (N)", |p| p.peak_force_n),
    ];
    for (k, (title, y_desc, of)) in scalars.iter().enumerate() {
        let (y0, y1) = range(points.iter().map(of), true);
        let mut c = captioned(
            &panels[k],
            (*title, 18),
            (slo..shi.max(slo + 1.0), y0..y1.max(y0 + 1e-6)),
            ("sigma_c (Pa, grain-grain, physics.md 3)", y_desc),
            &e,
        )?;
        let mut line: Vec<(f64, f64)> = points.iter().map(|p| (p.sigma_c_pa, of(p))).collect();
        line.sort_by(|a, b| a.0.total_cmp(&b.0));
        c.draw_series(LineSeries::new(line.clone(), blue.mix(0.5)))
            .map_err(|x| e(&x))?;
        c.draw_series(line.iter().map(|&p| Circle::new(p, 5, blue.filled())))
            .map_err(|x| e(&x))?;
    }
    let series: [(&str, &str, Trace); 2] = [
        ("arm compression", "compression (cm)", |b| {
            b.arm
                .iter()
                .map(|a| (a.t, a.compression_m * 100.0))
                .collect()
        }),
        ("force on the head", "force (N)", |b| b.wrench.clone()),
    ];
    trace_panels(&panels[4..6], &series, traces, &e)?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}
