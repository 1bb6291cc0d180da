//! The three output files of a KF-GINS run, written one epoch at a time:
//!
//! | file | columns |
//! |---|---|
//! | `KF_GINS_Navresult.nav` | GPS week, sow, lat, lon [deg], h [m], vN vE vD [m/s], roll pitch yaw [deg] |
//! | `KF_GINS_IMU_ERR.txt` | sow, gyro bias xyz [deg/h], accel bias xyz [mGal], gyro scale xyz [ppm], accel scale xyz [ppm] |
//! | `KF_GINS_STD.txt` | sow, pos σ NED [m], vel σ NED [m/s], att σ roll pitch yaw [deg], gyro bias σ [deg/h], accel bias σ [mGal], gyro scale σ [ppm], accel scale σ [ppm] |
//!
//! Times: each writer is created in a [`TimeBase`] (`create_in`; `create` = seconds of an
//! unknown week) and writes every epoch's time as [`TimeBase::week_sow`] gives it: the week
//! (0 when not known, as KF-GINS's own results) in the first column of the nav result, the
//! seconds of week in the time column of all three (the IMU error and σ layouts have no week
//! column).
//!
//! Every `write_epoch` takes SI units (rad, rad/s, m/s², dimensionless scale factors) and
//! converts. Numbers are written with a fixed number of decimals: [`LATLON_DECIMALS`] for
//! latitude and longitude (1e-10° ≈ 11 µm), [`DECIMALS`] for every other column — at least
//! KF-GINS's own precision, correctly rounded. Columns are separated by one space.
//!
//! Each writer owns a background thread that formats and writes blocks of 4096 epochs, so a
//! `write_epoch` only copies its numbers. Call `finish` to flush and see write errors
//! (dropping a writer flushes too but cannot report a failure); a write error shows up at
//! the latest in `finish`.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use egi_kernels::params::{DEG, HOUR_S, MGAL, PPM};
use egi_kernels::state::{ATT, BA, BG, N_STATES, POS, SA, SG, VEL};
use egi_kernels::NavState;

use std::sync::mpsc::{sync_channel, SyncSender};
use std::thread::JoinHandle;

use super::error::KfGinsError;
use super::fmt::{fixed_fast, push_fixed_slow, FIXED_FAST_MAX};
use crate::TimeBase;

pub const NAV_RESULT_FILE: &str = "KF_GINS_Navresult.nav";
pub const IMU_ERR_FILE: &str = "KF_GINS_IMU_ERR.txt";
pub const STD_FILE: &str = "KF_GINS_STD.txt";

/// Decimals of latitude and longitude in degrees.
pub const LATLON_DECIMALS: usize = 10;
/// Decimals of every other output column.
pub const DECIMALS: usize = 9;

/// Epochs per block handed to the formatting thread.
const BLOCK_EPOCHS: usize = 4096;
/// Blocks in flight between the caller and the formatting thread.
const BLOCKS_IN_FLIGHT: usize = 4;

const RAD_S_TO_DEG_H: f64 = HOUR_S / DEG;
const M_S2_TO_MGAL: f64 = 1.0 / MGAL;
const TO_PPM: f64 = 1.0 / PPM;

/// Column layout of one output file.
#[derive(Clone)]
struct Layout {
    /// Decimals of each column (its length is the number of values per epoch).
    decimals: Vec<usize>,
}

/// Format a block of epochs (row-major values) into text.
fn format_block(layout: &Layout, values: &[f64], out: &mut Vec<u8>) {
    let ncols = layout.decimals.len();
    let mut line = [0u8; 512];
    for row in values.chunks_exact(ncols) {
        let mut n = 0;
        for (k, (&v, &d)) in row.iter().zip(&layout.decimals).enumerate() {
            // Room for the separator, the widest fast-path number and the final '\n'.
            if n + 2 + FIXED_FAST_MAX > line.len() {
                out.extend_from_slice(&line[..n]);
                n = 0;
            }
            if k > 0 {
                line[n] = b' ';
                n += 1;
            }
            match fixed_fast(&mut line[n..], v, d) {
                Some(w) => n += w,
                None => {
                    out.extend_from_slice(&line[..n]);
                    n = 0;
                    push_fixed_slow(out, v, d);
                }
            }
        }
        line[n] = b'\n';
        out.extend_from_slice(&line[..n + 1]);
    }
}

/// A text file written by a background thread: the caller appends raw values (cheap), full
/// blocks go over a bounded channel to the thread, which formats and writes them. Formatting
/// and the kernel's copy of the text thus run beside the filter instead of inside it.
struct LineFile {
    path: PathBuf,
    ncols: usize,
    block: Vec<f64>,
    tx: Option<SyncSender<Vec<f64>>>,
    worker: Option<JoinHandle<std::io::Result<()>>>,
    epochs: usize,
}

impl LineFile {
    fn create(path: &Path, layout: Layout) -> Result<Self, KfGinsError> {
        let mut file = File::create(path).map_err(|e| KfGinsError::io(path, e))?;
        let ncols = layout.decimals.len();
        let (tx, rx) = sync_channel::<Vec<f64>>(BLOCKS_IN_FLIGHT);
        let worker = std::thread::Builder::new()
            .name("kfgins-writer".into())
            .spawn(move || -> std::io::Result<()> {
                let mut text = Vec::with_capacity(BLOCK_EPOCHS * (ncols * 20 + 8));
                for block in rx {
                    text.clear();
                    format_block(&layout, &block, &mut text);
                    file.write_all(&text)?;
                }
                file.flush()
            })
            .map_err(|e| KfGinsError::io(path, e))?;
        Ok(LineFile {
            path: path.to_path_buf(),
            ncols,
            block: Vec::with_capacity(BLOCK_EPOCHS * ncols),
            tx: Some(tx),
            worker: Some(worker),
            epochs: 0,
        })
    }

    #[inline]
    fn push(&mut self, values: &[f64]) -> Result<(), KfGinsError> {
        debug_assert_eq!(values.len(), self.ncols);
        self.block.extend_from_slice(values);
        self.epochs += 1;
        if self.block.len() >= BLOCK_EPOCHS * self.ncols {
            self.send_block()?;
        }
        Ok(())
    }

    fn send_block(&mut self) -> Result<(), KfGinsError> {
        let block = std::mem::replace(&mut self.block, Vec::with_capacity(BLOCK_EPOCHS * self.ncols));
        let sent = self.tx.as_ref().map(|tx| tx.send(block).is_ok()).unwrap_or(false);
        if sent {
            Ok(())
        } else {
            // The thread stopped: it hit a write error. Collect it.
            self.tx = None;
            Err(self
                .join()
                .err()
                .unwrap_or_else(|| KfGinsError::io(&self.path, std::io::Error::other("writer thread stopped"))))
        }
    }

    fn join(&mut self) -> Result<(), KfGinsError> {
        match self.worker.take() {
            Some(w) => match w.join() {
                Ok(r) => r.map_err(|e| KfGinsError::io(&self.path, e)),
                Err(_) => Err(KfGinsError::io(&self.path, std::io::Error::other("writer thread panicked"))),
            },
            None => Ok(()),
        }
    }

    fn finish(mut self) -> Result<usize, KfGinsError> {
        if !self.block.is_empty() {
            self.send_block()?;
        }
        self.tx = None;
        self.join()?;
        Ok(self.epochs)
    }
}

impl Drop for LineFile {
    fn drop(&mut self) {
        if self.tx.is_some() && !self.block.is_empty() {
            let _ = self.send_block();
        }
        self.tx = None;
        let _ = self.join();
    }
}

/// Streaming writer of `KF_GINS_Navresult.nav`.
pub struct NavResultWriter {
    out: LineFile,
    time_base: TimeBase,
}

impl NavResultWriter {
    /// Times as seconds of an unknown week (week column 0, as KF-GINS writes).
    pub fn create(path: impl AsRef<Path>) -> Result<Self, KfGinsError> {
        Self::create_in(path, TimeBase::UNKNOWN_WEEK)
    }

    /// Times in `base`, written as GPS week and seconds of week.
    pub fn create_in(path: impl AsRef<Path>, time_base: TimeBase) -> Result<Self, KfGinsError> {
        // week (a whole number), sow, lat, lon, then the rest
        let mut decimals = vec![DECIMALS; 11];
        decimals[0] = 0;
        decimals[2] = LATLON_DECIMALS;
        decimals[3] = LATLON_DECIMALS;
        Ok(NavResultWriter { out: LineFile::create(path.as_ref(), Layout { decimals })?, time_base })
    }

    /// One epoch: position (lat, lon in rad, h in m), velocity NED (m/s), roll/pitch/yaw (rad).
    #[inline]
    pub fn write_epoch(
        &mut self,
        t_s: f64,
        lat_lon_rad_h_m: [f64; 3],
        vel_ned_m_s: [f64; 3],
        rpy_rad: [f64; 3],
    ) -> Result<(), KfGinsError> {
        let [lat, lon, h] = lat_lon_rad_h_m;
        let (week, sow) = self.time_base.week_sow(t_s);
        let v = [
            week as f64,
            sow,
            lat.to_degrees(),
            lon.to_degrees(),
            h,
            vel_ned_m_s[0],
            vel_ned_m_s[1],
            vel_ned_m_s[2],
            rpy_rad[0].to_degrees(),
            rpy_rad[1].to_degrees(),
            rpy_rad[2].to_degrees(),
        ];
        self.out.push(&v)
    }

    #[inline]
    pub fn write_state(&mut self, s: &NavState) -> Result<(), KfGinsError> {
        self.write_epoch(s.t_s, [s.lat_rad, s.lon_rad, s.h_m], s.vel_ned_m_s, s.rpy_rad)
    }

    /// Flush; returns the number of epochs written.
    pub fn finish(self) -> Result<usize, KfGinsError> {
        self.out.finish()
    }
}

/// Streaming writer of `KF_GINS_IMU_ERR.txt`.
pub struct ImuErrWriter {
    out: LineFile,
    time_base: TimeBase,
}

impl ImuErrWriter {
    /// Times as seconds of an unknown week (written as they are).
    pub fn create(path: impl AsRef<Path>) -> Result<Self, KfGinsError> {
        Self::create_in(path, TimeBase::UNKNOWN_WEEK)
    }

    /// Times in `base`, written as seconds of week.
    pub fn create_in(path: impl AsRef<Path>, time_base: TimeBase) -> Result<Self, KfGinsError> {
        Ok(ImuErrWriter { out: LineFile::create(path.as_ref(), Layout { decimals: vec![DECIMALS; 13] })?, time_base })
    }

    /// One epoch of estimated IMU errors: gyro bias (rad/s), accel bias (m/s²), gyro and accel
    /// scale factors (dimensionless), body axes.
    #[inline]
    pub fn write_epoch(
        &mut self,
        t_s: f64,
        gyro_bias_rad_s: [f64; 3],
        accel_bias_m_s2: [f64; 3],
        gyro_scale: [f64; 3],
        accel_scale: [f64; 3],
    ) -> Result<(), KfGinsError> {
        let mut v = [0.0; 13];
        v[0] = self.time_base.week_sow(t_s).1;
        for k in 0..3 {
            v[1 + k] = gyro_bias_rad_s[k] * RAD_S_TO_DEG_H;
            v[4 + k] = accel_bias_m_s2[k] * M_S2_TO_MGAL;
            v[7 + k] = gyro_scale[k] * TO_PPM;
            v[10 + k] = accel_scale[k] * TO_PPM;
        }
        self.out.push(&v)
    }

    pub fn finish(self) -> Result<usize, KfGinsError> {
        self.out.finish()
    }
}

/// Streaming writer of `KF_GINS_STD.txt`.
pub struct StdWriter {
    out: LineFile,
    time_base: TimeBase,
}

impl StdWriter {
    /// Times as seconds of an unknown week (written as they are).
    pub fn create(path: impl AsRef<Path>) -> Result<Self, KfGinsError> {
        Self::create_in(path, TimeBase::UNKNOWN_WEEK)
    }

    /// Times in `base`, written as seconds of week.
    pub fn create_in(path: impl AsRef<Path>, time_base: TimeBase) -> Result<Self, KfGinsError> {
        Ok(StdWriter { out: LineFile::create(path.as_ref(), Layout { decimals: vec![DECIMALS; 22] })?, time_base })
    }

    /// One epoch of standard deviations in SI units (attitude σ in rad).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn write_epoch(
        &mut self,
        t_s: f64,
        pos_std_ned_m: [f64; 3],
        vel_std_ned_m_s: [f64; 3],
        att_std_rad: [f64; 3],
        gyro_bias_std_rad_s: [f64; 3],
        accel_bias_std_m_s2: [f64; 3],
        gyro_scale_std: [f64; 3],
        accel_scale_std: [f64; 3],
    ) -> Result<(), KfGinsError> {
        let mut v = [0.0; 22];
        v[0] = self.time_base.week_sow(t_s).1;
        for k in 0..3 {
            v[1 + k] = pos_std_ned_m[k];
            v[4 + k] = vel_std_ned_m_s[k];
            v[7 + k] = att_std_rad[k].to_degrees();
            v[10 + k] = gyro_bias_std_rad_s[k] * RAD_S_TO_DEG_H;
            v[13 + k] = accel_bias_std_m_s2[k] * M_S2_TO_MGAL;
            v[16 + k] = gyro_scale_std[k] * TO_PPM;
            v[19 + k] = accel_scale_std[k] * TO_PPM;
        }
        self.out.push(&v)
    }

    /// One epoch from the error-state σ in the order of `egi_kernels::state` (e.g. the square
    /// roots of the covariance diagonal): the paper's 21, KF-GINS's columns (its file has none
    /// for the fixes' Gauss-Markov error, `MP`, which is left out).
    #[inline]
    pub fn write_epoch_state_std(&mut self, t_s: f64, std: &[f64; N_STATES]) -> Result<(), KfGinsError> {
        let b = |i: usize| [std[i], std[i + 1], std[i + 2]];
        self.write_epoch(t_s, b(POS), b(VEL), b(ATT), b(BG), b(BA), b(SG), b(SA))
    }

    pub fn finish(self) -> Result<usize, KfGinsError> {
        self.out.finish()
    }
}

/// The three output files in one folder.
pub struct KfGinsOutputs {
    pub nav: NavResultWriter,
    pub imu_err: ImuErrWriter,
    pub std: StdWriter,
}

impl KfGinsOutputs {
    /// Create `dir` if needed, and the three files in it (existing files are overwritten);
    /// times as seconds of an unknown week.
    pub fn create(dir: impl AsRef<Path>) -> Result<Self, KfGinsError> {
        Self::create_in(dir, TimeBase::UNKNOWN_WEEK)
    }

    /// As [`KfGinsOutputs::create`], times in `base`.
    pub fn create_in(dir: impl AsRef<Path>, base: TimeBase) -> Result<Self, KfGinsError> {
        let dir = dir.as_ref();
        std::fs::create_dir_all(dir).map_err(|e| KfGinsError::io(dir, e))?;
        Ok(KfGinsOutputs {
            nav: NavResultWriter::create_in(dir.join(NAV_RESULT_FILE), base)?,
            imu_err: ImuErrWriter::create_in(dir.join(IMU_ERR_FILE), base)?,
            std: StdWriter::create_in(dir.join(STD_FILE), base)?,
        })
    }

    /// Flush all three; returns the epochs written to each (nav, imu_err, std).
    pub fn finish(self) -> Result<[usize; 3], KfGinsError> {
        Ok([self.nav.finish()?, self.imu_err.finish()?, self.std.finish()?])
    }
}
