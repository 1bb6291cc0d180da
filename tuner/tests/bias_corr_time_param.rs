//! The bias correlation times as search parameters keep a random-walk bias a random walk
//! (its encoded τ < 0): the value sets |τ|, the sign stays.

use egi_kernels::params::{ACCEL_BIAS, GYRO_BIAS};
use egi_kernels::FilterParams;
use egi_tuner::ParamId;

#[test]
fn corr_time_parameters_set_the_magnitude_and_keep_the_model() {
    let mut p = FilterParams::default();
    p.imu_noise.corr_time_s[ACCEL_BIAS] = -500.0; // random walk
    p.imu_noise.corr_time_s[GYRO_BIAS] = 3600.0; // Gauss-Markov
    ParamId::AccelBiasCorrTimeH.set(&mut p, 0.5);
    ParamId::GyroBiasCorrTimeH.set(&mut p, 2.0);
    assert_eq!(p.imu_noise.corr_time_s[ACCEL_BIAS], -1800.0);
    assert_eq!(p.imu_noise.corr_time_s[GYRO_BIAS], 7200.0);
    assert_eq!(ParamId::AccelBiasCorrTimeH.get(&p), 0.5);
    assert_eq!(ParamId::GyroBiasCorrTimeH.get(&p), 2.0);
    // the space file in tuner/spaces parses
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/spaces/bias-model.toml");
    let s = egi_tuner::SearchSpace::from_path(std::path::Path::new(path)).expect("bias-model.toml");
    assert!(s.index_of(ParamId::AccelBiasCorrTimeH).is_some() && s.index_of(ParamId::GyroBiasCorrTimeH).is_some());
}
