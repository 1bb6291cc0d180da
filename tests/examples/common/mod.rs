//! What the scenario examples share: their command line `[scenario] [seeds]`.

/// The scenario (default `urban`) and the comma list of seeds (default the ten urban seeds of
/// BENCHMARKS.md) from the command line.
pub fn scenario_and_seeds() -> Result<(String, Vec<u64>), std::num::ParseIntError> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scenario = args.first().map(String::as_str).unwrap_or("urban").to_string();
    let seeds = args
        .get(1)
        .map(String::as_str)
        .unwrap_or("1,2,3,5,11,7,13,17,19,23")
        .split(',')
        .map(str::parse)
        .collect::<Result<_, _>>()?;
    Ok((scenario, seeds))
}
