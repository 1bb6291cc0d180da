//! A reference trajectory as delimited text in ECEF: one row per pose, position, velocity and
//! the attitude as a quaternion that rotates the body's forward-right-down axes into ECEF
//! (Hamilton, scalar first), e.g. comma2k19's post-processed pose.
//!
//! Column names: `t` (time) and, for `gps-week-sow`, `week`; `x_ecef_m`, `y_ecef_m`,
//! `z_ecef_m`; `vx_ecef_m_s`, `vy_ecef_m_s`, `vz_ecef_m_s`; `qw`, `qx`, `qy`, `qz`; `-` skips a
//! column. Every one of them is required. The delimited-text handling (delimiter, header, cut
//! lines, bad rows, repeated or backward stamps) is the IMU reader's ([`super::csv_table`]). On
//! top of it:
//! - a position below 6000 km or above 7000 km from the earth's centre stops the read (not
//!   ECEF metres);
//! - a quaternion whose norm is off 1 by more than 1e-3 stops the read (not a unit quaternion,
//!   or its columns in the wrong order).

use std::path::Path;

use egi_kernels::{earth, rot::euler_from_dcm, NavState};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::csv_imu::TimeColumns;
use super::csv_table::{check_spec, read_table, Col, TableSpec};
use super::{read_all, ReadReport, RecordedError};

/// How to read a pose CSV.
#[derive(Clone, Debug, PartialEq)]
pub struct CsvPoseSpec {
    /// One name per column, in file order (see the module docs).
    pub columns: Vec<String>,
    pub time: TimeColumns,
    /// The factor that turns the `t` column into seconds (after `clock-ms`'s 1/1000).
    pub time_scale: f64,
}

/// The column names in value-slot order (slots 0..10), then `t` and `week`.
const NAMES: [&str; 12] = [
    "x_ecef_m",
    "y_ecef_m",
    "z_ecef_m",
    "vx_ecef_m_s",
    "vy_ecef_m_s",
    "vz_ecef_m_s",
    "qw",
    "qx",
    "qy",
    "qz",
    "t",
    "week",
];
const KEY: &str = "reference.columns";
/// A position in ECEF metres lies this far from the earth's centre (m).
const ECEF_RADIUS_RANGE_M: (f64, f64) = (6.0e6, 7.0e6);
/// Largest |‖q‖ − 1| of an attitude quaternion.
const QUAT_NORM_TOL: f64 = 1e-3;

fn layout(spec: &CsvPoseSpec, file: &str) -> Result<Vec<Col>, RecordedError> {
    let has_week = spec.columns.iter().any(|c| c.trim() == "week");
    let week_base = spec.time == TimeColumns::GpsWeekSow;
    check_spec(file, spec.columns.len(), 11, spec.time_scale, week_base, has_week, (KEY, "reference.time_scale"))?;
    let mut seen = [0u8; NAMES.len()];
    let mut cols = Vec::with_capacity(spec.columns.len());
    for name in &spec.columns {
        let n = name.trim();
        let col = match NAMES.iter().position(|k| *k == n) {
            Some(i) => {
                seen[i] += 1;
                if seen[i] > 1 {
                    return Err(RecordedError::parse(file, 0, format!("column \"{n}\" named twice"), Some(KEY)));
                }
                match i {
                    10 => Col::T,
                    11 => Col::Week,
                    s => Col::Value { slot: s, missing_ok: false },
                }
            }
            None if n == "-" || n.is_empty() => Col::Skip,
            None => {
                return Err(RecordedError::parse(
                    file,
                    0,
                    format!("unknown column \"{n}\"; expected {} or -", NAMES.join(", ")),
                    Some(KEY),
                ))
            }
        };
        cols.push(col);
    }
    let missing: Vec<&str> = NAMES[..11].iter().zip(&seen).filter(|(_, s)| **s == 0).map(|(n, _)| *n).collect();
    if !missing.is_empty() {
        return Err(RecordedError::parse(file, 0, format!("columns must name {}", missing.join(", ")), Some(KEY)));
    }
    Ok(cols)
}

/// Reads a pose CSV: the poses with `t_s` in seconds of the column's own base (see
/// [`TimeColumns`]; the caller maps them onto the drive's clock), geodetic position, NED
/// velocity and roll/pitch/yaw of ned_from_body.
pub fn read_csv_pose(path: &Path, spec: &CsvPoseSpec) -> Result<(Vec<NavState>, ReadReport), RecordedError> {
    let (bytes, name) = read_all(path)?;
    read_csv_pose_bytes(&bytes, &name, spec)
}

/// Reads pose CSV text from memory; `file_name` is used in reports and errors.
pub fn read_csv_pose_bytes(
    bytes: &[u8],
    file_name: &str,
    spec: &CsvPoseSpec,
) -> Result<(Vec<NavState>, ReadReport), RecordedError> {
    let cols = layout(spec, file_name)?;
    let t_scale = spec.time.seconds_per_unit(spec.time_scale);
    let mut report = ReadReport::new(file_name);
    let table_spec = TableSpec { cols: &cols, names: &spec.columns, key: KEY, t_scale };
    let table = read_table(bytes, file_name, &table_spec, &mut report)?;
    let mut out = Vec::with_capacity(table.rows.len());
    for r in &table.rows {
        let p_ecef = Vector3::new(r.v[0], r.v[1], r.v[2]);
        let radius = p_ecef.norm();
        if !(ECEF_RADIUS_RANGE_M.0..=ECEF_RADIUS_RANGE_M.1).contains(&radius) {
            return Err(RecordedError::parse(
                file_name,
                r.line,
                format!("position {radius:.0} m from the earth's centre: not ECEF metres"),
                Some(KEY),
            ));
        }
        let q = Quaternion::new(r.v[6], r.v[7], r.v[8], r.v[9]);
        if (q.norm() - 1.0).abs() > QUAT_NORM_TOL {
            return Err(RecordedError::parse(
                file_name,
                r.line,
                format!(
                    "attitude quaternion of norm {:.6}: not a unit quaternion (columns qw, qx, qy, qz in that order?)",
                    q.norm()
                ),
                Some(KEY),
            ));
        }
        let (lat_rad, lon_rad, h_m) = earth::geodetic_from_ecef(&p_ecef);
        let ned_from_ecef = earth::ned_from_ecef(lat_rad, lon_rad);
        let vel = ned_from_ecef * Vector3::new(r.v[3], r.v[4], r.v[5]);
        let ecef_from_body = *UnitQuaternion::from_quaternion(q).to_rotation_matrix().matrix();
        out.push(NavState {
            t_s: r.t,
            lat_rad,
            lon_rad,
            h_m,
            vel_ned_m_s: vel.into(),
            rpy_rad: euler_from_dcm(&(ned_from_ecef * ecef_from_body)),
        });
    }
    report.skipped.sort_by_key(|s| s.line);
    report.records = out.len();
    Ok((out, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The columns in a file's order: `week`, `t`, then the value slots.
    fn columns() -> Vec<String> {
        [NAMES[11], NAMES[10]].into_iter().chain(NAMES[..10].iter().copied()).map(String::from).collect()
    }

    fn spec() -> CsvPoseSpec {
        CsvPoseSpec { columns: columns(), time: TimeColumns::GpsWeekSow, time_scale: 1.0 }
    }

    /// A row at a geodetic place with NED velocity and roll/pitch/yaw, written as ECEF.
    fn row(t: f64, lat_deg: f64, lon_deg: f64, h_m: f64, vel_ned: [f64; 3], rpy_deg: [f64; 3]) -> String {
        let (lat, lon) = (lat_deg.to_radians(), lon_deg.to_radians());
        let p = earth::ecef_from_geodetic(lat, lon, h_m);
        let ecef_from_ned = earth::ned_from_ecef(lat, lon).transpose();
        let v = ecef_from_ned * Vector3::from(vel_ned);
        let rpy = rpy_deg.map(f64::to_radians);
        let c = ecef_from_ned * egi_kernels::rot::dcm_from_euler(&rpy);
        let q = UnitQuaternion::from_matrix(&c);
        format!(
            "2012,{t},{:.4},{:.4},{:.4},{:.5},{:.5},{:.5},{:.9},{:.9},{:.9},{:.9}\n",
            p.x, p.y, p.z, v.x, v.y, v.z, q.w, q.i, q.j, q.k
        )
    }

    #[test]
    fn an_ecef_pose_reads_back_as_the_geodetic_position_ned_velocity_and_attitude_it_was_made_of() {
        let text = format!(
            "gps_week,gps_sow,x,y,z,vx,vy,vz,qw,qx,qy,qz\n{}{}",
            row(404106.4, 37.721, -122.4723, 31.6, [7.9, 0.3, 0.1], [1.5, -2.0, 2.1]),
            row(404106.45, 37.72101, -122.4723, 31.6, [8.0, 0.3, 0.1], [1.5, -2.0, 95.0])
        );
        let (poses, report) = read_csv_pose_bytes(text.as_bytes(), "pose.csv", &spec()).unwrap();
        assert_eq!(poses.len(), 2);
        assert_eq!(report.records, 2);
        let p = &poses[0];
        assert!((p.t_s - (2012.0 * 604800.0 + 404106.4)).abs() < 1e-6, "{}", p.t_s);
        assert!((p.lat_rad.to_degrees() - 37.721).abs() < 1e-8 && (p.lon_rad.to_degrees() + 122.4723).abs() < 1e-8);
        assert!((p.h_m - 31.6).abs() < 1e-3, "{}", p.h_m);
        for (got, want) in p.vel_ned_m_s.iter().zip([7.9, 0.3, 0.1]) {
            assert!((got - want).abs() < 1e-4, "{:?}", p.vel_ned_m_s);
        }
        for (got, want) in p.rpy_rad.iter().zip([1.5, -2.0, 2.1]) {
            assert!((got.to_degrees() - want).abs() < 1e-5, "{:?}", p.rpy_rad);
        }
        assert!((poses[1].rpy_rad[2].to_degrees() - 95.0).abs() < 1e-5);
    }

    #[test]
    fn a_non_unit_quaternion_names_its_line_and_the_columns_key() {
        let good = row(1.0, 37.7, -122.4, 30.0, [8.0, 0.0, 0.0], [0.0, 0.0, 0.0]);
        let bad = good.replacen("2012,1,", "2012,2,", 1);
        let bad = {
            let mut f: Vec<&str> = bad.trim_end().split(',').collect();
            f[8] = "0.2";
            format!("{}\n", f.join(","))
        };
        let e = read_csv_pose_bytes(format!("{good}{bad}").as_bytes(), "pose.csv", &spec()).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("pose.csv:2:") && msg.contains("not a unit quaternion"), "{msg}");
        assert_eq!(e.key(), Some(KEY));
    }

    #[test]
    fn geodetic_degrees_in_the_ecef_columns_are_refused_with_the_line() {
        let text = "2012,1,37.7,-122.4,30.0,8,0,0,1,0,0,0\n";
        let e = read_csv_pose_bytes(text.as_bytes(), "pose.csv", &spec()).unwrap_err();
        assert!(e.to_string().contains("pose.csv:1:") && e.to_string().contains("not ECEF metres"), "{e}");
    }

    #[test]
    fn a_missing_attitude_column_is_named() {
        let mut s = spec();
        s.columns[11] = "-".into();
        let e = read_csv_pose_bytes(b"", "pose.csv", &s).unwrap_err();
        assert!(e.to_string().contains("columns must name qz") && e.key() == Some(KEY), "{e}");
    }
}
