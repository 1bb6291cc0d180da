//! NMEA 0183 position fixes: GGA for position and fix quality, GST for σ, RMC/ZDA for the date.
//!
//! Any talker (GP, GN, GL, GA, BD…) is read. A checksum, when present, is verified (a bad one
//! skips the sentence). Times in NMEA are UTC time of day; the date comes from RMC or ZDA
//! sentences in the file (they win), else from [`NmeaOptions::date`]; with neither the read
//! fails naming `gnss.date`. Each time of day is placed on the day that puts it within 12 h of
//! the previous stamp, so midnight rollovers are followed.
//!
//! σ: from a GST sentence of the same epoch (lat σ, lon σ, alt σ) when there is one, else
//! HDOP × UERE horizontally and 1.5 × that vertically, with UERE [`NmeaOptions::uere_m`]
//! (default [`DEFAULT_UERE_M`] = 3.0 m, a typical single-frequency user range error).
//! Height = altitude above the geoid + geoid separation (ellipsoidal); a GGA without the
//! separation keeps the altitude and is counted in [`Nmea::geoid_separation_missing`].

use std::collections::HashMap;
use std::path::Path;

use egi_kernels::SolutionType;

use super::{gpstime, lines, parse_f64, read_all, show, trim, ReadReport, RecordedError};

/// Default user-equivalent range error for the HDOP σ model, m.
pub const DEFAULT_UERE_M: f64 = 3.0;
/// Vertical σ = this × horizontal σ in the HDOP model.
pub const VERTICAL_OVER_HORIZONTAL: f64 = 1.5;

/// Where a fix's σ came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum SigmaSource {
    /// The GST sentence of the same epoch.
    Gst,
    /// HDOP × UERE.
    Hdop,
}

/// One GGA fix.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct NmeaFix {
    /// 1-based line of the GGA sentence.
    pub line: usize,
    pub t_gps_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    /// Ellipsoidal height, m.
    pub h_m: f64,
    pub std_ned_m: [f64; 3],
    pub solution: SolutionType,
    pub sigma_source: SigmaSource,
}

/// Reader options.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NmeaOptions {
    /// UTC date (y, m, d) of the first fix, used when the file has no RMC/ZDA.
    pub date: Option<(i32, u32, u32)>,
    /// User-equivalent range error for σ = HDOP × UERE, m.
    pub uere_m: f64,
}

impl Default for NmeaOptions {
    fn default() -> Self {
        NmeaOptions { date: None, uere_m: DEFAULT_UERE_M }
    }
}

/// What [`read_nmea`] read.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Nmea {
    pub fixes: Vec<NmeaFix>,
    /// GGA fixes without a geoid separation (their height is above the geoid).
    pub geoid_separation_missing: usize,
    /// Where the date came from: "RMC", "ZDA" or "option".
    pub date_source: &'static str,
}

/// Verifies the checksum and returns the sentence body between '$' and '*'.
fn body(l: &[u8]) -> Result<&[u8], &'static str> {
    let start = l.iter().position(|&b| b == b'$' || b == b'!').ok_or("not an NMEA sentence")?;
    let s = &l[start + 1..];
    match s.iter().position(|&b| b == b'*') {
        Some(star) => {
            let (b, cs) = (&s[..star], trim(&s[star + 1..]));
            let want = std::str::from_utf8(cs.get(..2).ok_or("cut checksum")?)
                .ok()
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or("unreadable checksum")?;
            let got = b.iter().fold(0u8, |a, &c| a ^ c);
            if got != want {
                return Err("bad checksum");
            }
            Ok(b)
        }
        None => Ok(s),
    }
}

/// hhmmss.ss → seconds of day.
fn tod(f: &[u8]) -> Option<f64> {
    if f.len() < 6 || !f[..6].iter().all(u8::is_ascii_digit) {
        return None;
    }
    let d = |i: usize| (f[i] - b'0') as f64;
    let (h, m) = (d(0) * 10.0 + d(1), d(2) * 10.0 + d(3));
    let s = parse_f64(&f[4..])?;
    if h > 23.0 || m > 59.0 || !(0.0..61.0).contains(&s) {
        return None;
    }
    Some(h * 3600.0 + m * 60.0 + s)
}

/// ddmm.mmmm / dddmm.mmmm with hemisphere → degrees.
fn angle(v: &[u8], hemi: &[u8], pos: u8, neg: u8) -> Option<f64> {
    let x = parse_f64(v)?;
    if !x.is_finite() || x < 0.0 {
        return None;
    }
    let deg = (x / 100.0).floor();
    let min = x - deg * 100.0;
    if min >= 60.0 {
        return None;
    }
    let a = deg + min / 60.0;
    match hemi {
        [h] if *h == pos => Some(a),
        [h] if *h == neg => Some(-a),
        _ => None,
    }
}

struct Gga {
    line: usize,
    t: f64,
    lat: f64,
    lon: f64,
    h: f64,
    hdop: Option<f64>,
    solution: SolutionType,
    sep_missing: bool,
}

/// Places times of day on absolute UTC days: each within 12 h of the previous reference.
struct Clock {
    /// Reference: (day number since 1970, seconds of day).
    reference: Option<(i64, f64)>,
}

impl Clock {
    fn place(&mut self, tod: f64) -> Option<i64> {
        let (day, rtod) = self.reference?;
        let day = if tod - rtod > 43_200.0 {
            day - 1
        } else if rtod - tod > 43_200.0 {
            day + 1
        } else {
            day
        };
        self.reference = Some((day, tod));
        Some(day)
    }
}

fn gps_of(day: i64, tod: f64) -> f64 {
    if tod >= 86_399.0 {
        // 23:59:59 and a leap second 23:59:60 after it: count from 23:59:59.
        return gps_of(day, 86_398.0) + (tod - 86_398.0);
    }
    let (y, mo, d) = gpstime::civil_from_days(day);
    let h = (tod / 3600.0).floor();
    let mi = ((tod - h * 3600.0) / 60.0).floor();
    gpstime::gps_from_utc(y, mo, d, h as u32, mi as u32, tod - h * 3600.0 - mi * 60.0)
}

/// Reads NMEA 0183 fixes from a file.
pub fn read_nmea(path: &Path, opts: &NmeaOptions) -> Result<(Nmea, ReadReport), RecordedError> {
    let (bytes, name) = read_all(path)?;
    read_nmea_bytes(&bytes, &name, opts)
}

/// A date sentence's (day, tod).
fn date_of(kind: &[u8], f: &[&[u8]]) -> Option<(i64, f64)> {
    match kind {
        b"RMC" => {
            let t = tod(f.get(1)?)?;
            let d = f.get(9)?;
            if d.len() != 6 || !d.iter().all(u8::is_ascii_digit) {
                return None;
            }
            let n = |i: usize| ((d[i] - b'0') * 10 + (d[i + 1] - b'0')) as u32;
            let (dd, mm, yy) = (n(0), n(2), n(4));
            let y = if yy >= 80 { 1900 + yy as i32 } else { 2000 + yy as i32 };
            gpstime::valid_date(y, mm, dd).then(|| (gpstime::days_from_civil(y, mm, dd), t))
        }
        b"ZDA" => {
            let t = tod(f.get(1)?)?;
            let num = |i: usize| std::str::from_utf8(f.get(i)?).ok()?.parse::<u32>().ok();
            let (dd, mm, y) = (num(2)?, num(3)?, num(4)? as i32);
            (gpstime::valid_date(y, mm, dd) && (1980..=2200).contains(&y))
                .then(|| (gpstime::days_from_civil(y, mm, dd), t))
        }
        _ => None,
    }
}

/// Reads NMEA 0183 fixes from memory; `file` names it in reports and errors.
pub fn read_nmea_bytes(bytes: &[u8], file: &str, opts: &NmeaOptions) -> Result<(Nmea, ReadReport), RecordedError> {
    let mut report = ReadReport::new(file);
    let mut fields: Vec<&[u8]> = Vec::with_capacity(24);

    // Pass 1: the first date sentence seeds the clock.
    let mut seed: Option<(i64, f64, &'static str)> = None;
    for (_, raw) in lines(bytes) {
        let Ok(b) = body(trim(raw)) else { continue };
        fields.clear();
        fields.extend(b.split(|&c| c == b','));
        let Some(kind) = fields.first().and_then(|id| id.get(2..5)) else { continue };
        if let Some((day, t)) = date_of(kind, &fields) {
            seed = Some((day, t, if kind == b"RMC" { "RMC" } else { "ZDA" }));
            break;
        }
    }
    let mut clock = Clock { reference: seed.map(|(d, t, _)| (d, t)) };
    let mut date_source = seed.map_or("option", |s| s.2);
    let mut need_option = seed.is_none();

    let mut ggas: Vec<Gga> = Vec::new();
    let mut gst: HashMap<i64, [f64; 3]> = HashMap::new();

    for (ln, raw) in lines(bytes) {
        let l = trim(raw);
        if l.is_empty() {
            continue;
        }
        let b = match body(l) {
            Ok(b) => b,
            Err(why) => {
                report.skip_line(ln, why);
                continue;
            }
        };
        fields.clear();
        fields.extend(b.split(|&c| c == b','));
        let id = fields.first().copied().unwrap_or(&[]);
        let Some(kind) = id.get(2..5).filter(|_| id.len() == 5 && id[0] != b'P') else {
            report.skip_line(ln, format!("sentence {} not used", show(id)));
            continue;
        };
        match kind {
            b"RMC" | b"ZDA" => {
                if let Some((day, t)) = date_of(kind, &fields) {
                    clock.reference = Some((day, t));
                    if need_option {
                        need_option = false;
                        date_source = if kind == b"RMC" { "RMC" } else { "ZDA" };
                    }
                }
            }
            b"GGA" | b"GST" => {
                let f = |i: usize| fields.get(i).copied().unwrap_or(&[]);
                let Some(t) = tod(f(1)) else {
                    report.skip_line(ln, format!("{} without a readable time", show(kind)));
                    continue;
                };
                if clock.reference.is_none() {
                    match opts.date {
                        Some((y, m, d)) if gpstime::valid_date(y, m, d) => {
                            clock.reference = Some((gpstime::days_from_civil(y, m, d), t));
                        }
                        Some((y, m, d)) => {
                            return Err(RecordedError::parse(
                                file,
                                ln,
                                format!("date {y}-{m:02}-{d:02} does not exist"),
                                Some("gnss.date"),
                            ))
                        }
                        None => return Err(RecordedError::parse(
                            file,
                            ln,
                            "NMEA times are UTC time of day only and the file has no RMC or ZDA sentence with a date",
                            Some("gnss.date"),
                        )),
                    }
                }
                let Some(day) = clock.place(t) else { continue };
                let t_gps = gps_of(day, t);
                if kind == b"GST" {
                    let s = [parse_f64(f(6)), parse_f64(f(7)), parse_f64(f(8))];
                    if let [Some(a), Some(b), Some(c)] = s {
                        if [a, b, c].iter().all(|v| v.is_finite() && *v >= 0.0) {
                            gst.insert((t_gps * 1000.0).round() as i64, [a, b, c]);
                        }
                    }
                    continue;
                }
                let q = match std::str::from_utf8(f(6)).ok().and_then(|s| s.parse::<u8>().ok()) {
                    Some(q) => q,
                    None => {
                        report.skip_line(ln, "GGA without a fix quality");
                        continue;
                    }
                };
                let solution = match q {
                    4 => SolutionType::RtkFixed,
                    5 => SolutionType::RtkFloat,
                    2 => SolutionType::Dgnss,
                    1 => SolutionType::Single,
                    0 => {
                        report.skip_line(ln, "no fix (quality 0)");
                        continue;
                    }
                    6 => {
                        report.skip_line(ln, "dead reckoning (quality 6), not a GNSS fix");
                        continue;
                    }
                    q => {
                        report.skip_line(ln, format!("fix quality {q} not used"));
                        continue;
                    }
                };
                let (Some(lat), Some(lon)) = (angle(f(2), f(3), b'N', b'S'), angle(f(4), f(5), b'E', b'W')) else {
                    report.skip_line(ln, "GGA without a readable position");
                    continue;
                };
                if lat.abs() > 90.0 || lon.abs() > 180.0 {
                    report.skip_line(ln, "GGA position out of range");
                    continue;
                }
                let Some(alt) = parse_f64(f(9)).filter(|v| v.is_finite()) else {
                    report.skip_line(ln, "GGA without a readable altitude");
                    continue;
                };
                let sep = parse_f64(f(11)).filter(|v| v.is_finite());
                let hdop = parse_f64(f(8)).filter(|v| v.is_finite() && *v > 0.0);
                let h = alt + sep.unwrap_or(0.0);
                ggas.push(Gga { line: ln, t: t_gps, lat, lon, h, hdop, solution, sep_missing: sep.is_none() });
            }
            _ => report.skip_line(ln, format!("sentence {} not used", show(kind))),
        }
    }

    let mut fixes = Vec::with_capacity(ggas.len());
    let mut last_t = f64::NEG_INFINITY;
    let mut geoid_separation_missing = 0usize;
    for g in ggas {
        let key = (g.t * 1000.0).round() as i64;
        let (std_ned_m, sigma_source) = match gst.get(&key) {
            Some(s) => ([s[0], s[1], s[2]], SigmaSource::Gst),
            None => match g.hdop {
                Some(hd) => {
                    let sh = hd * opts.uere_m;
                    ([sh, sh, VERTICAL_OVER_HORIZONTAL * sh], SigmaSource::Hdop)
                }
                None => {
                    report.skip_line(g.line, "no GST and no HDOP for σ");
                    continue;
                }
            },
        };
        if g.t <= last_t {
            report.skip_line(g.line, if g.t == last_t { "repeated epoch" } else { "time went backwards" });
            continue;
        }
        last_t = g.t;
        geoid_separation_missing += g.sep_missing as usize;
        fixes.push(NmeaFix {
            line: g.line,
            t_gps_s: g.t,
            lat_rad: g.lat.to_radians(),
            lon_rad: g.lon.to_radians(),
            h_m: g.h,
            std_ned_m,
            solution: g.solution,
            sigma_source,
        });
    }
    report.skipped.sort_by_key(|s| s.line);
    if fixes.is_empty() {
        return Err(RecordedError::parse(file, 0, "no usable GGA fixes", None));
    }
    report.records = fixes.len();
    Ok((Nmea { fixes, geoid_separation_missing, date_source }, report))
}
