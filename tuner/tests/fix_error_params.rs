//! The fixes' Gauss-Markov error as search parameters: they set and read the two fields, the
//! default space takes them only where the base has the state on, and the shipped space file
//! that searches them from off parses.

use egi_kernels::FilterParams;
use egi_tuner::{ParamId, SearchSpace};

#[test]
fn fix_error_parameters_round_trip_and_join_the_default_space_only_where_on() {
    let mut p = FilterParams::default();
    assert_eq!(p.updates.gnss_multipath_std_scale, 0.0, "off by default");
    let off = SearchSpace::default_for(&p);
    assert!(
        off.index_of(ParamId::GnssMultipathStdScale).is_none() && off.index_of(ParamId::GnssMultipathTauS).is_none()
    );
    ParamId::GnssMultipathStdScale.set(&mut p, 2.0);
    ParamId::GnssMultipathTauS.set(&mut p, 20.0);
    assert_eq!((p.updates.gnss_multipath_std_scale, p.updates.gnss_multipath_tau_s), (2.0, 20.0));
    assert_eq!(ParamId::GnssMultipathTauS.get(&p), 20.0);
    let on = SearchSpace::default_for(&p);
    let spec = on.get(ParamId::GnssMultipathTauS).expect("searched where the base has it on");
    let u = on.encode(&on.read(&p));
    assert!(u.iter().all(|x| (0.0..=1.0).contains(x)), "the base lies inside the space: {u:?}");
    assert_eq!(on.len(), off.len() + 2, "{spec:?}");
    // a search of σ alone while the base's τ is 0 changes nothing, and says so
    let mut only_sigma = FilterParams::default();
    only_sigma.updates.gnss_multipath_tau_s = 0.0;
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/spaces/gnss-fix-error.toml");
    let s = SearchSpace::from_path(std::path::Path::new(path)).expect("gnss-fix-error.toml");
    assert!(s.index_of(ParamId::GnssMultipathStdScale).is_some() && s.index_of(ParamId::GnssMultipathTauS).is_some());
    assert!(
        s.warnings(&only_sigma).iter().all(|w| !w.contains("gnss_multipath")),
        "both searched: {:?}",
        s.warnings(&only_sigma)
    );
    use egi_tuner::space::{ParamSpec, Scale};
    let sigma = SearchSpace::new(vec![ParamSpec::free(ParamId::GnssMultipathStdScale, 1.0, 4.0, Scale::Log)]).unwrap();
    let w = sigma.warnings(&only_sigma);
    assert!(w.iter().any(|w| w.contains("gnss_multipath_std_scale") && w.contains("disabled")), "{w:?}");
}
