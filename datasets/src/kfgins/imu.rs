//! KF-GINS IMU text: `sow dθx dθy dθz dvx dvy dvz [extra]`, increments over the interval that
//! ends at `sow`, rad and m/s, body axes forward-right-down. 7 columns, or 8 (or
//! `imudatalen`) of which only the first 7 are used (the others must still be numbers).

use std::path::Path;

use egi_kernels::ImuSample;

use super::error::{KfGinsError, LineError};
use super::fmt::push_exact;
use super::text::{read_text, ReadMode, ReadReport, TextFormat};
use super::writeutil::{check_finite, write_records};

pub(crate) struct ImuFormat {
    allowed: Vec<usize>,
}

impl TextFormat for ImuFormat {
    type Record = ImuSample;
    fn allowed_columns(&self) -> &[usize] {
        &self.allowed
    }
    #[inline]
    fn build(&self, v: &[f64]) -> Result<ImuSample, LineError> {
        Ok(ImuSample { t_s: v[0], dtheta_rad: [v[1], v[2], v[3]], dvel_m_s: [v[4], v[5], v[6]] })
    }
    fn time_s(r: &ImuSample) -> f64 {
        r.t_s
    }
}

/// Read a KF-GINS IMU file with 7 or 8 columns (the first data line fixes which).
pub fn read_imu(path: impl AsRef<Path>, mode: ReadMode) -> Result<ReadReport<ImuSample>, KfGinsError> {
    read_text(path.as_ref(), &ImuFormat { allowed: vec![7, 8] }, mode)
}

/// Read a KF-GINS IMU file whose lines must have exactly `columns` columns (the YAML's
/// `imudatalen`, at least 7 and at most 16).
pub fn read_imu_columns(
    path: impl AsRef<Path>,
    columns: usize,
    mode: ReadMode,
) -> Result<ReadReport<ImuSample>, KfGinsError> {
    let path = path.as_ref();
    if !(7..=16).contains(&columns) {
        return Err(KfGinsError::ConfigValue {
            path: path.to_path_buf(),
            field: "imudatalen".into(),
            message: format!("{columns} columns: must be between 7 and 16"),
        });
    }
    read_text(path, &ImuFormat { allowed: vec![columns] }, mode)
}

/// Write a 7-column KF-GINS IMU file. Every number is written in its shortest exact form, so
/// reading the file back gives the same samples bit for bit. Time order is not checked (a
/// simulator may write duplicated stamps on purpose); non-finite values are refused.
pub fn write_imu(path: impl AsRef<Path>, samples: &[ImuSample]) -> Result<(), KfGinsError> {
    const NAMES: [&str; 7] =
        ["t_s", "dtheta_x_rad", "dtheta_y_rad", "dtheta_z_rad", "dvel_x_m_s", "dvel_y_m_s", "dvel_z_m_s"];
    write_records(path.as_ref(), samples.len(), |buf, ryu_buf, i| {
        let s = &samples[i];
        let v = [s.t_s, s.dtheta_rad[0], s.dtheta_rad[1], s.dtheta_rad[2], s.dvel_m_s[0], s.dvel_m_s[1], s.dvel_m_s[2]];
        check_finite(&NAMES, &v)?;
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
