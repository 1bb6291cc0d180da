//! KF-GINS GNSS text.
//!
//! - 7 columns: `sow lat_deg lon_deg h_m std_n_m std_e_m std_d_m`.
//! - 13 columns (POSVEL form): the same 7, then `vn ve vd` (m/s) and their σ `std_vn std_ve
//!   std_vd` (m/s). This column layout is the one issue 2 specifies (σ of position in
//!   columns 5-7, 1-based).
//!
//! Positions are of the antenna. The file carries no solution type: every fix is read as
//! [`SolutionType::RtkFixed`] (KF-GINS's demo data is all RTK-fixed and KF-GINS weighs fixes
//! only by their σ; our filter's per-type R scale for `RtkFixed` therefore applies).

use std::path::Path;

use egi_kernels::{GnssFix, SolutionType};

use super::error::{KfGinsError, LineError};
use super::fmt::{degrees_for_round_trip, push_exact};
use super::text::{check_range, read_text, ReadMode, ReadReport, TextFormat};
use super::writeutil::{check_finite, write_records};

/// A GNSS record with the velocity of the 13-column form, when the file has it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GnssPosVel {
    pub fix: GnssFix,
    /// Velocity north/east/down, m/s (13-column files only).
    pub vel_ned_m_s: Option<[f64; 3]>,
    /// σ of the velocity north/east/down, m/s (13-column files only).
    pub vel_std_ned_m_s: Option<[f64; 3]>,
}

pub(crate) struct GnssFormat;

impl TextFormat for GnssFormat {
    type Record = GnssPosVel;
    fn allowed_columns(&self) -> &[usize] {
        &[7, 13]
    }
    #[inline]
    fn build(&self, v: &[f64]) -> Result<GnssPosVel, LineError> {
        let lat = check_range(v[1], 2, "latitude", -90.0, 90.0, "-90 to 90 deg")?;
        let lon = check_range(v[2], 3, "longitude", -180.0, 360.0, "-180 to 360 deg")?;
        let mut std = [0.0; 3];
        for k in 0..3 {
            std[k] = check_range(v[4 + k], 5 + k, "position std", 0.0, f64::MAX, "σ >= 0 m")?;
        }
        let fix = GnssFix {
            t_s: v[0],
            lat_rad: lat.to_radians(),
            lon_rad: lon.to_radians(),
            h_m: v[3],
            std_ned_m: std,
            solution: SolutionType::RtkFixed,
        };
        if v.len() == 13 {
            let mut vstd = [0.0; 3];
            for k in 0..3 {
                vstd[k] = check_range(v[10 + k], 11 + k, "velocity std", 0.0, f64::MAX, "σ >= 0 m/s")?;
            }
            Ok(GnssPosVel { fix, vel_ned_m_s: Some([v[7], v[8], v[9]]), vel_std_ned_m_s: Some(vstd) })
        } else {
            Ok(GnssPosVel { fix, vel_ned_m_s: None, vel_std_ned_m_s: None })
        }
    }
    fn time_s(r: &GnssPosVel) -> f64 {
        r.fix.t_s
    }
}

/// Read a 7- or 13-column KF-GINS GNSS file, with the velocity columns when present.
pub fn read_gnss_posvel(path: impl AsRef<Path>, mode: ReadMode) -> Result<ReadReport<GnssPosVel>, KfGinsError> {
    read_text(path.as_ref(), &GnssFormat, mode)
}

/// Read a 7- or 13-column KF-GINS GNSS file as position fixes. The velocity columns of the
/// 13-column form are checked but not returned here (see [`read_gnss_posvel`]).
pub fn read_gnss(path: impl AsRef<Path>, mode: ReadMode) -> Result<ReadReport<GnssFix>, KfGinsError> {
    let r = read_gnss_posvel(path, mode)?;
    Ok(ReadReport {
        path: r.path,
        records: r.records.into_iter().map(|p| p.fix).collect(),
        skipped: r.skipped,
        columns: r.columns,
        lines: r.lines,
        comment_or_blank_lines: r.comment_or_blank_lines,
    })
}

/// Write a 7-column KF-GINS GNSS file (the solution type is not written). Reading it back
/// gives the same fixes bit for bit (latitude and longitude: see `degrees_for_round_trip`;
/// exact for any fix that was itself read from degrees, otherwise within 1 ulp).
pub fn write_gnss(path: impl AsRef<Path>, fixes: &[GnssFix]) -> Result<(), KfGinsError> {
    const NAMES: [&str; 7] = ["t_s", "lat", "lon", "h_m", "std_n_m", "std_e_m", "std_d_m"];
    write_records(path.as_ref(), fixes.len(), |buf, ryu_buf, i| {
        let f = &fixes[i];
        let v = [
            f.t_s,
            degrees_for_round_trip(f.lat_rad),
            degrees_for_round_trip(f.lon_rad),
            f.h_m,
            f.std_ned_m[0],
            f.std_ned_m[1],
            f.std_ned_m[2],
        ];
        check_finite(&NAMES, &v)?;
        if !(-90.0..=90.0).contains(&v[1]) {
            return Err(format!("latitude {} deg out of range", v[1]));
        }
        if !(-180.0..=360.0).contains(&v[2]) {
            return Err(format!("longitude {} deg out of range", v[2]));
        }
        if f.std_ned_m.iter().any(|s| *s < 0.0) {
            return Err(format!("negative σ {:?}", f.std_ned_m));
        }
        for (k, x) in v.iter().enumerate() {
            if k > 0 {
                buf.push(b' ');
            }
            push_exact(buf, *x, ryu_buf);
        }
        buf.push(b'\n');
        Ok(())
    })
}
