//! RTKLIB solution files (`.pos`, RTKLIB's "out-solformat" llh or xyz).
//!
//! The reader finds the column header line (`%  GPST  latitude(deg) ...` or `%  UTC ...`)
//! among the `%` lines and locates every column by its name, so header variants (velocity
//! columns `vn ve vu`, xyz's `vx vy vz`, extra or missing columns, any spacing, comma field
//! separators) are all read the same way. Time is "YYYY/MM/DD HH:MM:SS.sss" or "WEEK TOW",
//! on GPST or UTC as the header says (UTC goes through the leap-second table). Positions are
//! decimal degrees, degrees-minutes-seconds (three fields, RTKLIB's dms option) or ECEF
//! metres, converted here to WGS-84 geodetic (Bowring's formula) with the ECEF covariance
//! rotated into NED. ENU baseline output cannot be read: it has no absolute position.
//!
//! Skipped and reported: a cut last line, lines with NaN, a non-number, too few fields, a zero
//! position or a Q that is no solution type; epochs whose time does not advance.

use std::path::Path;

use egi_kernels::earth::{geodetic_from_ecef, ned_from_ecef};
use egi_kernels::SolutionType;
use nalgebra::{Matrix3, Vector3};

use super::{gpstime, lines, parse_f64, read_all, show, trim, ReadReport, RecordedError};

/// One solution epoch.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PosRecord {
    /// 1-based line in the file.
    pub line: usize,
    /// GPS seconds.
    pub t_gps_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    /// Ellipsoidal height, m.
    pub h_m: f64,
    /// RTKLIB quality: 1 fix, 2 float, 3 sbas, 4 dgps, 5 single, 6 ppp.
    pub q: u8,
    /// Number of satellites.
    pub ns: u32,
    /// σ north, east, down, m.
    pub std_ned_m: [f64; 3],
    /// Velocity NED, m/s, when the file has velocity columns.
    pub vel_ned_m_s: Option<[f64; 3]>,
    /// AR ratio, when the file has the column.
    pub ratio: Option<f64>,
}

/// The project's solution type of an RTKLIB Q (None: not a solution, the epoch is skipped).
pub fn solution_type(q: u8) -> Option<SolutionType> {
    match q {
        1 => Some(SolutionType::RtkFixed),
        2 => Some(SolutionType::RtkFloat),
        3 | 4 | 6 => Some(SolutionType::Dgnss),
        5 => Some(SolutionType::Single),
        _ => None,
    }
}

/// Time scale of the file's stamps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum PosTimeSystem {
    Gpst,
    Utc,
}

/// How positions are written.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum PosFormat {
    /// Latitude/longitude in decimal degrees, height.
    LlhDeg,
    /// Latitude/longitude as degrees minutes seconds (three fields each), height.
    LlhDms,
    /// ECEF x y z, m.
    Xyz,
}

/// What [`read_rtklib_pos`] read.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RtklibPos {
    pub records: Vec<PosRecord>,
    pub time_system: PosTimeSystem,
    pub format: PosFormat,
    /// Column names from the header (units stripped, lower case), time first.
    pub columns: Vec<String>,
    /// False when the file had no column header and RTKLIB's default llh layout was assumed.
    pub header_found: bool,
}

/// RTKLIB's default llh header, assumed when a file has none.
const DEFAULT_HEADER: &str =
    "GPST latitude(deg) longitude(deg) height(m) Q ns sdn(m) sde(m) sdu(m) sdne(m) sdeu(m) sdun(m) age(s) ratio";

fn tokens<'a>(l: &'a [u8], out: &mut Vec<&'a [u8]>) {
    out.clear();
    out.extend(l.split(|&b| b == b' ' || b == b'\t' || b == b',').filter(|t| !t.is_empty()));
}

/// Column name without its unit, lower case.
fn col_name(t: &[u8]) -> String {
    let s = String::from_utf8_lossy(t).to_lowercase();
    match s.find('(') {
        Some(i) => s[..i].to_string(),
        None => s,
    }
}

/// Where each named column starts in a data line.
struct Cols {
    names: Vec<String>,
    /// Data-token index of each header column.
    at: Vec<usize>,
    format: PosFormat,
    time_system: PosTimeSystem,
}

impl Cols {
    fn find(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name).map(|i| self.at[i])
    }
}

fn parse_header(toks: &[&[u8]], file: &str, line: usize) -> Result<Cols, RecordedError> {
    let time_system = match toks.first().map(|t| t.to_ascii_uppercase()) {
        Some(t) if t == b"GPST" => PosTimeSystem::Gpst,
        Some(t) if t == b"UTC" => PosTimeSystem::Utc,
        Some(t) => {
            return Err(RecordedError::parse(
                file,
                line,
                format!("time system {} is not read; write GPST or UTC (RTKLIB out-timesys)", show(&t)),
                None,
            ))
        }
        None => return Err(RecordedError::parse(file, line, "empty column header", None)),
    };
    let mut names = Vec::with_capacity(toks.len());
    let mut at = Vec::with_capacity(toks.len());
    let mut format = None;
    let mut idx = 0usize;
    for (i, t) in toks.iter().enumerate() {
        let name = if i == 0 { "time".to_string() } else { col_name(t) };
        let raw = String::from_utf8_lossy(t);
        let width = if i == 0 {
            2
        } else if (name == "latitude" || name == "longitude")
            && (raw.contains('\'') || raw.contains('"') || raw.contains("dms"))
        {
            format = Some(PosFormat::LlhDms);
            3
        } else {
            1
        };
        if name == "latitude" && format.is_none() {
            format = Some(PosFormat::LlhDeg);
        }
        if name == "x-ecef" {
            format = Some(PosFormat::Xyz);
        }
        if name.contains("baseline") {
            return Err(RecordedError::parse(
                file,
                line,
                "ENU baseline output has no absolute position; write llh or xyz (RTKLIB out-solformat)",
                None,
            ));
        }
        names.push(name);
        at.push(idx);
        idx += width;
    }
    let Some(format) = format else {
        return Err(RecordedError::parse(
            file,
            line,
            "column header has no latitude or x-ecef column; write llh or xyz (RTKLIB out-solformat)",
            None,
        ));
    };
    Ok(Cols { names, at, format, time_system })
}

/// Parses "YYYY/MM/DD" (or "-" separated) and "HH:MM:SS.sss".
fn parse_date_time(d: &[u8], t: &[u8]) -> Option<(i32, u32, u32, u32, u32, f64)> {
    let ds = std::str::from_utf8(d).ok()?;
    let ts = std::str::from_utf8(t).ok()?;
    let mut dp = ds.split(['/', '-']);
    let y: i32 = dp.next()?.parse().ok()?;
    let mo: u32 = dp.next()?.parse().ok()?;
    let dd: u32 = dp.next()?.parse().ok()?;
    let mut tp = ts.split(':');
    let h: u32 = tp.next()?.parse().ok()?;
    let mi: u32 = tp.next()?.parse().ok()?;
    let s: f64 = tp.next()?.parse().ok()?;
    if dp.next().is_some() || tp.next().is_some() || !gpstime::valid_date(y, mo, dd) {
        return None;
    }
    if !(1900..=2200).contains(&y) || h > 23 || mi > 59 || !(0.0..61.0).contains(&s) {
        return None;
    }
    Some((y, mo, dd, h, mi, s))
}

fn parse_time(a: &[u8], b: &[u8], sys: PosTimeSystem) -> Option<f64> {
    if a.contains(&b'/') || (a.contains(&b'-') && a.len() >= 8) {
        let (y, mo, d, h, mi, s) = parse_date_time(a, b)?;
        return Some(match sys {
            PosTimeSystem::Gpst => gpstime::gps_from_gpst_calendar(y, mo, d, h, mi, s),
            PosTimeSystem::Utc => gpstime::gps_from_utc(y, mo, d, h, mi, s),
        });
    }
    let week = parse_f64(a)?;
    let tow = parse_f64(b)?;
    if week.fract() != 0.0 || !(0.0..=1e5).contains(&week) || !(0.0..=gpstime::WEEK_S).contains(&tow) {
        return None;
    }
    let t = gpstime::gps_from_week_sow(week as i64, tow);
    Some(match sys {
        PosTimeSystem::Gpst => t,
        PosTimeSystem::Utc => gpstime::gps_from_unix_s(t + gpstime::GPS_EPOCH_UNIX_S),
    })
}

fn dms(toks: &[&[u8]], i: usize) -> Option<f64> {
    let d = parse_f64(toks.get(i)?)?;
    let m = parse_f64(toks.get(i + 1)?)?;
    let s = parse_f64(toks.get(i + 2)?)?;
    if !(0.0..60.0).contains(&m) || !(0.0..60.0).contains(&s) {
        return None;
    }
    let neg = toks.get(i)?.first() == Some(&b'-');
    let v = d.abs() + m / 60.0 + s / 3600.0;
    Some(if neg { -v } else { v })
}

/// Reads an RTKLIB solution file.
pub fn read_rtklib_pos(path: &Path) -> Result<(RtklibPos, ReadReport), RecordedError> {
    let (bytes, name) = read_all(path)?;
    read_rtklib_pos_bytes(&bytes, &name)
}

/// Why a data line was skipped (reason text) — cut-line detection relabels the last one.
fn bad_reason(what: &str, col: &str) -> String {
    format!("{what} in column {col}")
}

/// Reads an RTKLIB solution from memory; `file` names it in reports and errors.
pub fn read_rtklib_pos_bytes(bytes: &[u8], file: &str) -> Result<(RtklibPos, ReadReport), RecordedError> {
    let mut report = ReadReport::new(file);
    let mut cols: Option<Cols> = None;
    let mut header_found = false;
    let mut toks: Vec<&[u8]> = Vec::with_capacity(32);
    let mut records: Vec<PosRecord> = Vec::with_capacity(bytes.len() / 120 + 1);
    let mut last_t = f64::NEG_INFINITY;
    let mut last_data_line = 0usize;
    let mut last_bad: Option<(usize, usize)> = None; // (line, index into report.skipped)
    let mut data_lines = 0usize;

    for (ln, raw) in lines(bytes) {
        let l = trim(raw);
        if l.is_empty() {
            continue;
        }
        if l[0] == b'%' {
            tokens(&l[1..], &mut toks);
            let first = toks.first().map(|t| t.to_ascii_uppercase());
            let is_time_word = matches!(first.as_deref(), Some(b"GPST") | Some(b"UTC") | Some(b"JST"));
            if is_time_word && toks.len() >= 4 && data_lines == 0 {
                cols = Some(parse_header(&toks, file, ln)?);
                header_found = true;
            }
            continue;
        }
        data_lines += 1;
        last_data_line = ln;
        if cols.is_none() {
            let mut dt: Vec<&[u8]> = Vec::new();
            tokens(DEFAULT_HEADER.as_bytes(), &mut dt);
            cols = Some(parse_header(&dt, file, 0)?);
        }
        let Some(c) = cols.as_ref() else { continue };
        tokens(l, &mut toks);
        let mut skip = |report: &mut ReadReport, reason: String| {
            last_bad = Some((ln, report.skipped.len()));
            report.skip_line(ln, reason);
        };
        let need = c.at.last().copied().unwrap_or(0) + 1;
        // Columns after ratio (velocities…) may be absent on a whole file; require up to the
        // last column this reader needs.
        let num = |name: &str| -> Result<Option<f64>, String> {
            let Some(i) = c.find(name) else { return Ok(None) };
            let Some(t) = toks.get(i) else { return Err(format!("{} of {need} fields", toks.len())) };
            match parse_f64(t) {
                Some(v) if v.is_finite() => Ok(Some(v)),
                Some(_) => Err(bad_reason("NaN or infinite value", name)),
                None => Err(bad_reason("not a number", name)),
            }
        };
        let (Some(a), Some(b)) = (toks.first(), toks.get(1)) else {
            skip(&mut report, format!("{} of {need} fields", toks.len()));
            continue;
        };
        let Some(t) = parse_time(a, b, c.time_system) else {
            skip(&mut report, "unreadable time".to_string());
            continue;
        };
        let req =
            |name: &str| -> Result<f64, String> { num(name)?.ok_or_else(|| format!("no {name} column in the header")) };
        let parsed = (|| -> Result<PosRecord, String> {
            let (lat, lon, h, cov_ned, vel) = match c.format {
                PosFormat::LlhDeg | PosFormat::LlhDms => {
                    let (lat, lon) = if c.format == PosFormat::LlhDms {
                        let li = c.find("latitude").ok_or("no latitude column")?;
                        let oi = c.find("longitude").ok_or("no longitude column")?;
                        let lat = dms(&toks, li).ok_or_else(|| bad_reason("unreadable d m s", "latitude"))?;
                        let lon = dms(&toks, oi).ok_or_else(|| bad_reason("unreadable d m s", "longitude"))?;
                        (lat, lon)
                    } else {
                        (req("latitude")?, req("longitude")?)
                    };
                    let h = req("height")?;
                    if lat == 0.0 && lon == 0.0 && h == 0.0 {
                        return Err("zero position".into());
                    }
                    if lat.abs() > 90.0 || lon.abs() > 360.0 {
                        return Err("position out of range".into());
                    }
                    let s = [req("sdn")?, req("sde")?, req("sdu")?];
                    let vel = match (num("vn")?, num("ve")?, num("vu")?) {
                        (Some(n), Some(e), Some(u)) => Some([n, e, -u]),
                        _ => None,
                    };
                    (lat.to_radians(), lon.to_radians(), h, [s[0] * s[0], s[1] * s[1], s[2] * s[2]], vel)
                }
                PosFormat::Xyz => {
                    let p = Vector3::new(req("x-ecef")?, req("y-ecef")?, req("z-ecef")?);
                    if p.norm() < 1.0 {
                        return Err("zero position".into());
                    }
                    if p.norm() > 1e8 {
                        return Err("position out of range".into());
                    }
                    let (lat, lon, h) = geodetic_from_ecef(&p);
                    let sq = |v: f64| v * v.abs();
                    let (sx, sy, sz) = (req("sdx")?, req("sdy")?, req("sdz")?);
                    let (sxy, syz, szx) =
                        (num("sdxy")?.unwrap_or(0.0), num("sdyz")?.unwrap_or(0.0), num("sdzx")?.unwrap_or(0.0));
                    let cov = Matrix3::new(
                        sx * sx,
                        sq(sxy),
                        sq(szx), //
                        sq(sxy),
                        sy * sy,
                        sq(syz), //
                        sq(szx),
                        sq(syz),
                        sz * sz,
                    );
                    let r = ned_from_ecef(lat, lon);
                    let ned = r * cov * r.transpose();
                    let vel = match (num("vx")?, num("vy")?, num("vz")?) {
                        (Some(x), Some(y), Some(z)) => {
                            let v = r * Vector3::new(x, y, z);
                            Some([v.x, v.y, v.z])
                        }
                        _ => None,
                    };
                    (lat, lon, h, [ned[(0, 0)], ned[(1, 1)], ned[(2, 2)]], vel)
                }
            };
            let qf = req("q")?;
            if qf.fract() != 0.0 || !(0.0..=255.0).contains(&qf) {
                return Err(format!("Q={qf} is not a solution type"));
            }
            let q = qf as u8;
            if solution_type(q).is_none() {
                return Err(format!("Q={q} is not a solution type"));
            }
            let nsf = num("ns")?.unwrap_or(0.0);
            if nsf.fract() != 0.0 || !(0.0..=1000.0).contains(&nsf) {
                return Err(bad_reason("not a satellite count", "ns"));
            }
            let ratio = num("ratio")?;
            let std_ned_m = [cov_ned[0].max(0.0).sqrt(), cov_ned[1].max(0.0).sqrt(), cov_ned[2].max(0.0).sqrt()];
            Ok(PosRecord {
                line: ln,
                t_gps_s: t,
                lat_rad: lat,
                lon_rad: lon,
                h_m: h,
                q,
                ns: nsf as u32,
                std_ned_m,
                vel_ned_m_s: vel,
                ratio,
            })
        })();
        match parsed {
            Ok(r) => {
                if t <= last_t {
                    let reason = if t == last_t { "repeated epoch" } else { "time went backwards" };
                    report.skip_line(ln, reason);
                    continue;
                }
                last_t = t;
                records.push(r);
            }
            Err(e) => skip(&mut report, e),
        }
    }
    // A bad last line is a cut line.
    if let Some((ln, i)) = last_bad {
        if ln == last_data_line {
            if let Some(s) = report.skipped.get_mut(i) {
                s.reason = format!("cut line ({})", s.reason);
            }
        }
    }
    let Some(c) = cols else {
        return Err(RecordedError::parse(file, 0, "no solution lines (empty file or only % lines)", None));
    };
    if records.is_empty() {
        let first = report.skipped.first().and_then(|s| s.line).unwrap_or(0);
        let why = report.skipped.first().map(|s| s.reason.clone()).unwrap_or_default();
        return Err(RecordedError::parse(file, first, format!("no readable solution epochs ({why})"), None));
    }
    report.records = records.len();
    Ok((RtklibPos { records, time_system: c.time_system, format: c.format, columns: c.names, header_found }, report))
}
