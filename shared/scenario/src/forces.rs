//! Recorded operator forces (`[operator.force] kind = "file"`): a CSV file of rows `t,f1,f2`,
//! read when the scenario is resolved so that the model only ever sees the rows.

/// Parses a force file: rows `t,f1,f2`, an optional header line, times strictly increasing;
/// `#` comments and blank lines are skipped. Errors name the line of the file.
pub fn parse_force_csv(text: &str) -> Result<Vec<[f64; 3]>, String> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        // A row of the wrong length is reported below, with what was expected.
        .flexible(true)
        .from_reader(text.as_bytes());
    // csv's line count leaves out the comment and blank lines it skipped, and a record's start
    // is where the previous one ended: the file's line is counted up to where the record ends.
    let line_of = |end: u64| {
        let upto = text[..(end as usize).min(text.len())].trim_end_matches(['\r', '\n']);
        upto.matches('\n').count() + 1
    };
    let mut rows: Vec<[f64; 3]> = Vec::new();
    let mut record = csv::StringRecord::new();
    // With `&str` input and `flexible`, csv has no error left to report but an I/O one.
    while reader.read_record(&mut record).map_err(|e| e.to_string())? {
        let line = line_of(reader.position().byte());
        // csv skips a `#` line only when `#` is its first byte, and a line of spaces arrives as
        // one empty field.
        if record.iter().all(str::is_empty) || record[0].starts_with('#') {
            continue;
        }
        let parsed: Result<Vec<f64>, _> = record.iter().map(str::parse::<f64>).collect();
        let values = match parsed {
            Ok(v) => v,
            Err(_) if rows.is_empty() && line == 1 => continue, // a header
            Err(_) => return Err(format!("line {line}: expected numbers t,f1,f2")),
        };
        let [t, f1, f2] = values[..] else {
            return Err(format!(
                "line {line}: expected 3 columns t,f1,f2, found {}",
                values.len()
            ));
        };
        if !(t.is_finite() && f1.is_finite() && f2.is_finite()) {
            return Err(format!("line {line}: values must be finite"));
        }
        if rows.last().is_some_and(|r| r[0] >= t) {
            return Err(format!("line {line}: times must increase"));
        }
        rows.push([t, f1, f2]);
    }
    if rows.is_empty() {
        return Err("no rows".into());
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::parse_force_csv;

    #[test]
    fn a_header_comments_blank_lines_and_spaces_are_allowed() {
        let text =
            "t,f1,f2\n# recorded at 1 kHz\n\n0.0, 0.5 ,-1\r\n  # indented\n   \n0.1,1e-3,2\n";
        assert_eq!(
            parse_force_csv(text),
            Ok(vec![[0.0, 0.5, -1.0], [0.1, 1e-3, 2.0]])
        );
    }

    #[test]
    fn errors_name_the_line_of_the_file() {
        let cases = [
            ("0,0,0\n# c\n\n0,1,1\n", "line 4: times must increase"),
            ("0,0,0\n0.1,x,1\n", "line 2: expected numbers t,f1,f2"),
            ("# c\nt,f1,f2\n0,0,0\n", "line 2: expected numbers t,f1,f2"),
            ("0,0\n", "line 1: expected 3 columns t,f1,f2, found 2"),
            (
                "t,f1,f2\n0,0,0,0\n",
                "line 2: expected 3 columns t,f1,f2, found 4",
            ),
            ("0,nan,0\n", "line 1: values must be finite"),
            ("0,0,0\n0.1,1,inf\n", "line 2: values must be finite"),
            ("t,f1,f2\n", "no rows"),
            ("", "no rows"),
        ];
        for (text, error) in cases {
            assert_eq!(parse_force_csv(text), Err(error.to_string()), "{text:?}");
        }
    }
}
