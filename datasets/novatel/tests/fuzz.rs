//! Property test on mutated real logs: flip, insert and delete bytes, truncate. The decoder
//! must never panic, must account for every byte, must never report more good messages than
//! the original log has, and (without truncation) loses at most one message per mutation.
//!
//! Cases: `EGI_NOVATEL_FUZZ_CASES` (default 3000, about a second). docs/novatel.md records a
//! long run.

mod common;

use common::*;
use egi_novatel::*;
use proptest::prelude::*;
use std::sync::OnceLock;

struct Original {
    bytes: Vec<u8>,
    good: usize,
}

fn originals() -> &'static Vec<Original> {
    static O: OnceLock<Vec<Original>> = OnceLock::new();
    O.get_or_init(|| {
        // The four small logs whole, and the first 60 kB of the ProPak6 stream.
        LOGS.iter()
            .map(|n| {
                let mut b = read_log(n);
                b.truncate(60_000);
                let log = decode_bytes(&b);
                Original { good: log.messages.len() + log.duplicates, bytes: b }
            })
            .collect()
    })
}

#[derive(Clone, Debug)]
enum Mutation {
    Flip { at: usize, mask: u8 },
    Insert { at: usize, byte: u8 },
    Delete { at: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 1u8..=255).prop_map(|(at, mask)| Mutation::Flip { at, mask }),
        // Bias inserted bytes towards sync characters, the interesting ones.
        (
            any::<usize>(),
            prop_oneof![
                any::<u8>(),
                Just(0xAAu8),
                Just(0x44),
                Just(0x12),
                Just(b'#'),
                Just(b'*'),
                Just(b'$'),
                Just(b'\n')
            ]
        )
            .prop_map(|(at, byte)| Mutation::Insert { at, byte }),
        any::<usize>().prop_map(|at| Mutation::Delete { at }),
    ]
}

fn check(which: usize, muts: &[Mutation], truncate_to: Option<usize>) -> Result<(), TestCaseError> {
    let orig = &originals()[which];
    let mut b = orig.bytes.clone();
    for m in muts {
        match *m {
            Mutation::Flip { at, mask } if !b.is_empty() => {
                let i = at % b.len();
                b[i] ^= mask;
            }
            Mutation::Insert { at, byte } => {
                let i = at % (b.len() + 1);
                b.insert(i, byte);
            }
            Mutation::Delete { at } if !b.is_empty() => {
                let i = at % b.len();
                b.remove(i);
            }
            _ => {}
        }
    }
    if let Some(t) = truncate_to {
        b.truncate(t % (b.len() + 1));
    }
    let log = decode_bytes(&b);
    let kept: usize = log.messages.iter().map(|m| m.len).sum();
    let dup: usize = log.skipped.iter().filter(|s| s.kind == SkipKind::Duplicate).map(|s| s.len).sum();
    prop_assert_eq!(kept + dup + log.non_message_bytes + log.rejected_bytes, b.len());
    let good = log.messages.len() + log.duplicates;
    prop_assert!(good <= orig.good, "{} good messages from a log that has {}", good, orig.good);
    if truncate_to.is_none() {
        prop_assert!(good + muts.len() >= orig.good, "{} mutations lost {} messages", muts.len(), orig.good - good);
    }
    for s in &log.skipped {
        prop_assert!(s.offset + s.len <= b.len());
    }
    let _ = log.summary_json();
    Ok(())
}

fn cases() -> u32 {
    std::env::var("EGI_NOVATEL_FUZZ_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(3000)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mutated_logs_never_panic_and_never_gain_messages(
        which in 0usize..5,
        muts in proptest::collection::vec(mutation(), 1..12),
        truncate in proptest::option::weighted(0.2, any::<usize>()),
    ) {
        check(which, &muts, truncate)?;
    }
}
