//! A NovAtel log as a drive: BESTGNSSPOS/BESTPOS as GNSS (σ and solution type kept),
//! RAWIMU* (scale table or custom factors) else the corrected IMU logs as increments, and
//! INSPVA*/INSPVAX as the reference trajectory. Everything skipped is listed in `notes`.

use std::path::Path;

use egi_datasets::{Drive, DriveMeta};
use egi_novatel::convert::{restore_gravity_and_earth_rate, CorrImuSource, GnssSource, NavSource, RawImuConfig};
use egi_novatel::NovatelLog;

use crate::load::LoadError;
use crate::truth::TruthCursor;

fn note_skips<T>(what: &str, c: &egi_novatel::convert::Converted<T>, notes: &mut Vec<String>) {
    for (reason, n) in c.skip_counts() {
        notes.push(format!("{what}: skipped {n} messages: {reason}"));
    }
}

/// `imu_rate_hz`: the rate of the IMU behind corrected-IMU logs (CORRIMUDATA carries
/// increments over the log period, not the IMU's), from `--imu-rate-hz` or a manifest's
/// `imu.rate_hz`; without it the log's INSCONFIG IMU type decides, else there is no IMU.
pub fn drive_from_novatel(
    log: &NovatelLog,
    path: &Path,
    imu_rate_hz: Option<f64>,
    notes: &mut Vec<String>,
) -> Result<Drive, LoadError> {
    let gnss = log.gnss_fixes(GnssSource::Auto);
    note_skips("GNSS", &gnss, notes);
    let truth = log.nav_states(NavSource::Auto);
    note_skips("reference trajectory", &truth, notes);
    let has_raw =
        ["RAWIMU", "RAWIMUS", "RAWIMUX", "RAWIMUSX"].iter().any(|n| log.counts.get(*n).copied().unwrap_or(0) > 0);
    let imu = if has_raw {
        let c = log.raw_imu(&RawImuConfig::default())?;
        note_skips("IMU (RAWIMU)", &c, notes);
        c.items
    } else {
        match log.corrected_imu(CorrImuSource::Auto, imu_rate_hz) {
            Ok(c) => {
                note_skips("IMU (corrected)", &c, notes);
                // NovAtel removed gravity and earth rate: put them back along the reference
                let mut cur = TruthCursor::new(&truth.items, 1.0);
                let mut out = Vec::with_capacity(c.items.len());
                let mut prev_t: Option<f64> = None;
                let mut dropped = 0usize;
                for s in &c.items {
                    match (prev_t, cur.at(s.t_s)) {
                        (Some(t0), Some(nav)) => out.push(restore_gravity_and_earth_rate(s, &nav, s.t_s - t0)),
                        _ => dropped += 1,
                    }
                    prev_t = Some(s.t_s);
                }
                if dropped > 0 {
                    notes.push(format!("IMU (corrected): {dropped} samples outside the reference trajectory could not have gravity restored and were left out"));
                }
                out
            }
            Err(e) => {
                notes.push(format!(
                    "no IMU: {e} (give the IMU rate: --imu-rate-hz, or imu.rate_hz in a drive manifest)"
                ));
                Vec::new()
            }
        }
    };
    if imu.is_empty() && gnss.items.is_empty() {
        return Err(LoadError::Unusable { path: path.into(), msg: unusable_reason(log, notes) });
    }
    let rate = if imu.len() > 1 { (imu.len() - 1) as f64 / (imu[imu.len() - 1].t_s - imu[0].t_s) } else { 0.0 };
    Ok(Drive {
        imu,
        imu_true_t_s: None,
        gnss: gnss.items,
        truth: truth.items,
        reference_imu: None,
        meta: DriveMeta {
            scenario: path.display().to_string(),
            imu_rate_hz: rate,
            notes: vec![format!("converted from NovAtel log {}", path.display())],
            // NovAtel stamps GPS week and seconds: continuous GPS seconds (egi_novatel)
            time_base: Some(egi_datasets::TimeBase::GpsAbsolute),
            // RAWIMU counts are the sensor's increments over its own sample interval; the
            // corrected IMU logs are scaled to each log interval
            imu_increment_span: if has_raw {
                egi_kernels::ImuIncrementSpan::SampleInterval
            } else {
                egi_kernels::ImuIncrementSpan::StampInterval
            },
            ..DriveMeta::default()
        },
    })
}

/// Why a NovAtel log gives no drive, in words: what it holds and what each part lacks.
fn unusable_reason(log: &NovatelLog, notes: &[String]) -> String {
    let held: Vec<String> = log.counts.iter().map(|(k, v)| format!("{v} {k}")).collect();
    let mut why = Vec::new();
    if ["BESTGNSSPOS", "BESTPOS"].iter().all(|n| log.counts.get(*n).copied().unwrap_or(0) == 0) {
        let ins = ["INSPVA", "INSPVAS", "INSPVAX"].iter().any(|n| log.counts.get(*n).copied().unwrap_or(0) > 0);
        why.push(if ins {
            "no GNSS position fix: INSPVA*/INSPVAX are the INS solution (a reference, not a GNSS fix); log BESTGNSSPOS"
                .to_string()
        } else {
            "no GNSS position fix (BESTGNSSPOS or BESTPOS)".to_string()
        });
    }
    why.extend(notes.iter().cloned());
    format!(
        "no usable IMU or GNSS position data (the log holds {}): {}",
        if held.is_empty() { "no messages".to_string() } else { held.join(", ") },
        why.join("; ")
    )
}
