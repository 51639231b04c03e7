//! Recorded operator forces (`[operator.force] kind = "file"`): a CSV file of rows `t,f1,f2`,
//! read when the scenario is resolved so that the model only ever sees the rows.

/// Parses a force file: rows `t,f1,f2`, an optional header line, times strictly increasing.
pub fn parse_force_csv(text: &str) -> Result<Vec<[f64; 3]>, String> {
    let mut rows: Vec<[f64; 3]> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed: Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
        let values = match parsed {
            Ok(v) => v,
            Err(_) if rows.is_empty() && n == 0 => continue, // a header
            Err(_) => return Err(format!("line {}: expected numbers t,f1,f2", n + 1)),
        };
        let [t, f1, f2] = values[..] else {
            return Err(format!(
                "line {}: expected 3 columns t,f1,f2, found {}",
                n + 1,
                values.len()
            ));
        };
        if !(t.is_finite() && f1.is_finite() && f2.is_finite()) {
            return Err(format!("line {}: values must be finite", n + 1));
        }
        if rows.last().is_some_and(|r| r[0] >= t) {
            return Err(format!("line {}: times must increase", n + 1));
        }
        rows.push([t, f1, f2]);
    }
    if rows.is_empty() {
        return Err("no rows".into());
    }
    Ok(rows)
}
