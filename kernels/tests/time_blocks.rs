//! Time blocks of the truth errors (`metrics::TruthBlocks`, `BlockRun`, `BlockSpread`): which
//! block an instant falls in, the split of the decimated errors into fitted and held-out sums,
//! and the standard error of an RMS from the spread over blocks.

use egi_kernels::metrics::{BlockRun, CandidateMetrics, TruthBlocks};

#[test]
fn equal_blocks_cover_the_span_with_the_last_instant_in_the_last_block() {
    let b = TruthBlocks::over(10.0, 22.0, 12).unwrap();
    assert_eq!(b.index(5.0), 0, "before the start: block 0");
    assert_eq!(b.index(10.0), 0);
    assert_eq!(b.index(10.999), 0);
    assert_eq!(b.index(11.0 + 1e-9), 1);
    assert_eq!(b.index(21.5), 11);
    assert_eq!(b.index(22.0), 11, "the span's last instant");
    assert_eq!(b.index(f64::NAN), 0);
    for k in 0..12 {
        // the index is the largest k whose boundary is at or before t
        assert_eq!(b.index(b.boundary(k)), k);
        assert!(b.boundary(k) <= b.boundary(k + 1));
    }
    assert!(TruthBlocks::over(0.0, 10.0, 1).is_none() && TruthBlocks::over(3.0, 3.0, 12).is_none());
    assert!(!TruthBlocks::held_out(0) && TruthBlocks::held_out(1) && !TruthBlocks::held_out(10));
}

#[test]
fn odd_blocks_go_to_the_held_out_sums_and_both_parities_to_their_spread() {
    let blocks = TruthBlocks { start_s: 0.0, length_s: 1.0 };
    let mut m = CandidateMetrics::default();
    let mut run = BlockRun::default();
    for i in 0..60 {
        let t = i as f64 * 0.1;
        let k = blocks.index(t);
        let x = 1.0 + k as f64;
        m.add_decimated(&[x, x, 0.0, 0.0, 0.0, 0.0, 0.0], Some((k, &mut run)));
    }
    run.close(&mut m.block_spread);
    assert_eq!((m.pos_2d_m.count, m.held_out.pos_2d_m.count), (30, 30));
    // blocks 0, 2, 4 (x = 1, 3, 5) fitted; 1, 3, 5 (x = 2, 4, 6) held out
    assert!((m.pos_2d_m.sum_sq - 10.0 * (1.0 + 9.0 + 25.0)).abs() < 1e-9);
    assert!((m.held_out.pos_2d_m.sum_sq - 10.0 * (4.0 + 16.0 + 36.0)).abs() < 1e-9);
    assert_eq!((m.block_spread[0].blocks, m.block_spread[1].blocks), (3, 3));
    assert_eq!(m.block_spread[0].sum_n2, 300.0);
    let held = m.held_out_view().unwrap();
    assert_eq!(held.pos_2d_m, m.held_out.pos_2d_m);
    assert_eq!(held.block_spread[0], m.block_spread[1]);
    assert!(!held.has_time_blocks() || held.block_spread[1].blocks == 0);
    // without blocks nothing is held out
    let mut plain = CandidateMetrics::default();
    plain.add_decimated(&[1.0; 7], None);
    assert!(plain.held_out_view().is_none() && plain.held_out.is_empty());
}

/// The standard error from the spread over blocks is the spread of the RMS over repeated
/// drives: 12 blocks of 20 correlated samples (one error level per block, drawn at random),
/// 4000 drives; the mean reported standard error within 10 % of the RMS's own standard
/// deviation over the drives.
#[test]
fn the_block_standard_error_matches_the_rms_spread_over_repeated_drives() {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let blocks = TruthBlocks { start_s: 0.0, length_s: 1.0 };
    let (mut rms, mut se) = (Vec::new(), Vec::new());
    for _ in 0..4000 {
        let mut m = CandidateMetrics::default();
        let mut run = BlockRun::default();
        let mut level = 0.0;
        for i in 0..(24 * 20) {
            let t = i as f64 / 20.0;
            let k = blocks.index(t);
            if i % 20 == 0 {
                level = 0.5 + uniform();
            }
            let x = level * (1.0 + 0.1 * (uniform() - 0.5));
            m.add_decimated(&[x, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], Some((k, &mut run)));
        }
        run.close(&mut m.block_spread);
        assert_eq!(m.block_spread[0].blocks, 12);
        rms.push(m.pos_2d_m.rmse());
        se.push(m.block_spread[0].rmse_se(0, &m.pos_2d_m).unwrap());
    }
    let n = rms.len() as f64;
    let mean = rms.iter().sum::<f64>() / n;
    let sd = (rms.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let mean_se = se.iter().sum::<f64>() / n;
    assert!((mean_se / sd - 1.0).abs() < 0.10, "mean standard error {mean_se:.5} against the RMS's spread {sd:.5}");
    // one block has no spread to measure
    let mut one = CandidateMetrics::default();
    let mut run = BlockRun::default();
    one.add_decimated(&[1.0; 7], Some((0, &mut run)));
    run.close(&mut one.block_spread);
    assert!(one.block_spread[0].rmse_se(0, &one.pos_2d_m).is_none());
}
