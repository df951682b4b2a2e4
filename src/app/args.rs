//! Parsers of the command line's compound arguments.

/// A marker list like `1,2,3` as a mask over markers 1..4; an empty list
/// is no marker. An empty item (`1,,2`) or a marker named twice is refused.
pub(crate) fn parse_markers(s: &str) -> Result<[bool; 4], String> {
    let mut out = [false; 4];
    if s.trim().is_empty() {
        return Ok(out);
    }
    for part in s.split(',').map(str::trim) {
        if part.is_empty() {
            return Err(format!(
                "'{s}' has an empty item: give marker numbers like 1,2,4"
            ));
        }
        let k: usize = part
            .parse()
            .map_err(|_| format!("'{part}' is not a marker number 1..4"))?;
        if !(1..=4).contains(&k) {
            return Err(format!("marker {k} does not exist: markers are 1..4"));
        }
        if std::mem::replace(&mut out[k - 1], true) {
            return Err(format!("marker {k} is named twice in '{s}'"));
        }
    }
    Ok(out)
}

/// `X,Y,Z` as three finite numbers.
pub(crate) fn parse_triple(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("expected three comma-separated numbers, got '{s}'"));
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p.parse::<f64>().map_err(|e| format!("'{p}': {e}"))?;
        if !o.is_finite() {
            return Err(format!("'{p}' is not a finite number"));
        }
    }
    Ok(out)
}

/// A count of `N` given to a flag: a whole number from `MIN` to `MAX`, or a
/// message that says so (clap puts the flag's name before it). A negative
/// count reaches here rather than being taken for a flag of its own.
pub(crate) fn parse_count<const MIN: usize, const MAX: usize>(s: &str) -> Result<usize, String> {
    let range = format!("a count is a whole number from {MIN} to {MAX}");
    match s.trim().parse::<usize>() {
        Ok(n) if (MIN..=MAX).contains(&n) => Ok(n),
        Ok(n) => Err(format!("{range}, got {n}")),
        Err(_) => Err(format!("{range}, got '{s}'")),
    }
}

/// The flags that take `X,Y,Z` as one argument.
const TRIPLE_FLAGS: [&str; 2] = ["--target", "--joints"];

/// What to say of a command line that gives a triple's numbers as three
/// arguments (`--target 50 0 64`, which the parser answers with
/// "unexpected argument '0'"): join them with commas. None when the
/// command line has no such mistake.
pub fn triple_hint(args: &[String]) -> Option<String> {
    let number = |s: &String| !s.contains(',') && s.parse::<f64>().is_ok();
    args.windows(4).find_map(|w| {
        (TRIPLE_FLAGS.contains(&w[0].as_str()) && w[1..].iter().all(number)).then(|| {
            format!(
                "argument {}: takes X,Y,Z as one argument, joined with commas: {} {},{},{}",
                w[0], w[0], w[1], w[2], w[3]
            )
        })
    })
}
