//! NI VeriStand text logs, as VeriStand's logging writes them on the lab's cRIO: tab-separated,
//! one header row of channel names, one row per logged sample, numbers with the decimal separator
//! of the PC's locale (a comma on the lab's Norwegian PCs: `3,5`), and an `Absolute Time` channel
//! in seconds since 1904-01-01 00:00:00 UTC, LabVIEW's epoch:
//!
//! ```text
//! x_m            y_m        ...  Absolute Time
//! 1704,390684    21,164884  ...  3583382577,280021
//! ```
//!
//! The decimal separator is found from the data (the first row with a `,` or `.` in a field).
//! `Absolute Time` goes into [`Table::time_ns`] exactly: its decimal text is read as integer
//! seconds and nanoseconds, since an `f64` of 3.6·10⁹ s keeps only about 0.5 µs. Rows cut short
//! and empty fields follow [`super::table`]'s policy.

use std::path::Path;

use super::error::Result;
use super::table::{
    lines, parse_table, read_text, DecimalSeparator, Delimiter, Epoch, Table, TableOptions, TimeColumn,
    TimeUnit,
};

/// The name of VeriStand's time channel.
pub const ABSOLUTE_TIME: &str = "Absolute Time";

/// The decimal separator of a VeriStand log's numbers: comma if the first data row that has a
/// `,` or `.` in a field has a comma, else point.
pub fn detect_decimal(text: &str) -> DecimalSeparator {
    let row = lines(text)
        .into_iter()
        .skip(1)
        .find(|l| l.text.split('\t').any(|f| f.contains([',', '.'])));
    match row {
        Some(l) if l.text.contains(',') => DecimalSeparator::Comma,
        _ => DecimalSeparator::Point,
    }
}

/// Whether the header row (the first non-blank line) names the `Absolute Time` channel.
fn has_absolute_time(text: &str) -> bool {
    lines(text)
        .into_iter()
        .find(|l| !l.text.trim().is_empty())
        .is_some_and(|l| l.text.split('\t').any(|f| f.trim() == ABSOLUTE_TIME))
}

/// Reads a VeriStand text log; `path` is used only in messages. The `Absolute Time` column stays
/// in [`Table::columns`] as well (seconds since 1904, as `f64`).
pub fn parse_veristand(text: &str, path: &Path) -> Result<Table> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let with_time = has_absolute_time(text);
    let options = TableOptions {
        delimiter: Delimiter::Tab,
        decimal: detect_decimal(text),
        comment_prefix: None,
        header_line: 0,
        time: with_time.then(|| TimeColumn {
            name: ABSOLUTE_TIME.to_string(),
            unit: TimeUnit::Seconds,
            epoch: Epoch::LabView1904,
        }),
    };
    let mut table = parse_table(text, path, &options)?;
    if !with_time {
        table
            .warnings
            .push(format!("no \"{ABSOLUTE_TIME}\" column; rows have no time stamp"));
    }
    Ok(table)
}

/// Reads the VeriStand text log at `path`.
pub fn read_veristand_file(path: &Path) -> Result<Table> {
    parse_veristand(&read_text(path)?, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    const COMMA: &str = "x_m\ty_m\tpsi_m\tAbsolute Time\n\
                         1704,390684\t21,164884\t2,786863\t3583382577,280021\n\
                         1704,375139\t21,193905\t2,790114\t3583382577,290021\n\
                         1704,375139\t21,193905\t2,790114\t3583382577,300021\n";

    fn parse(text: &str) -> Result<Table> {
        parse_veristand(text, Path::new("log.txt"))
    }

    fn error(text: &str) -> String {
        parse(text).expect_err("an error").to_string()
    }

    #[test]
    fn decimal_comma_and_absolute_time() {
        let t = parse(COMMA).unwrap();
        assert_eq!(t.columns, ["x_m", "y_m", "psi_m", "Absolute Time"]);
        assert_eq!(t.column("y_m").unwrap(), &[21.164884, 21.193905, 21.193905]);
        // 3583382577.280021 s after 1904-01-01 UTC is 2017-07-20 08:02:57.280021 UTC.
        assert_eq!(
            t.time_ns.as_deref().unwrap(),
            &[
                1_500_537_777_280_021_000,
                1_500_537_777_290_021_000,
                1_500_537_777_300_021_000
            ]
        );
        assert!(t.warnings.is_empty(), "{:?}", t.warnings);
    }

    #[test]
    fn decimal_point_crlf_and_trailing_tab() {
        let text = COMMA.replace(',', ".").replace('\n', "\t\r\n");
        let t = parse(&text).unwrap();
        assert_eq!(t.column("x_m").unwrap(), &[1704.390684, 1704.375139, 1704.375139]);
        assert_eq!(t.time_ns.unwrap()[0], 1_500_537_777_280_021_000);
    }

    #[test]
    fn time_is_exact_where_f64_is_not() {
        let text = "Absolute Time\n3583382577,280021001\n";
        let t = parse(text).unwrap();
        assert_eq!(t.time_ns.unwrap()[0], 1_500_537_777_280_021_001);
        let through_f64 = ((t.values[0][0] - 2_082_844_800.0) * 1e9) as i64;
        assert_ne!(
            through_f64, 1_500_537_777_280_021_001,
            "f64 would have lost the last digits"
        );
    }

    #[test]
    fn detects_the_separator_past_integer_rows() {
        assert_eq!(detect_decimal("a\tb\n0\t1\n0,5\t2\n"), DecimalSeparator::Comma);
        assert_eq!(detect_decimal("a\tb\n0\t1\n0.5\t2\n"), DecimalSeparator::Point);
        assert_eq!(detect_decimal("a\tb\n0\t1\n"), DecimalSeparator::Point);
    }

    #[test]
    fn without_absolute_time_a_warning() {
        let t = parse("a\tb\n0,5\t1\n").unwrap();
        assert!(t.time_ns.is_none());
        assert_eq!(
            t.warnings,
            ["no \"Absolute Time\" column; rows have no time stamp"]
        );
    }

    #[test]
    fn text_and_mixed_separators_name_line_and_column() {
        let m = error(&COMMA.replace(
            "21,193905\t2,790114\t3583382577,300021",
            "21,193905\tfault\t3583382577,300021",
        ));
        assert_eq!(m, "log.txt: line 4, column psi_m: \"fault\" is not a number");
        let m = error(&COMMA.replace("2,790114\t3583382577,290021", "2.790114\t3583382577,290021"));
        assert_eq!(
            m,
            "log.txt: line 3, column psi_m: \"2.790114\" has a decimal point; this file uses decimal commas"
        );
        let m = error(&COMMA.replace("3583382577,290021", "3583382577,29x"));
        assert_eq!(
            m,
            "log.txt: line 3, column Absolute Time: \"3583382577,29x\" is not a number"
        );
    }

    #[test]
    fn field_counts() {
        let m = error(&COMMA.replace("\t3583382577,290021", ""));
        assert_eq!(
            m,
            "log.txt: line 3, column Absolute Time: row ends after 3 of 4 fields"
        );
        let m = error(&COMMA.replace("\t3583382577,290021", "\t3583382577,290021\t1,0"));
        assert_eq!(m, "log.txt: line 3, column 5: 5 fields, the header has 4 columns");
        let t = parse(&COMMA[..COMMA.len() - 20]).unwrap();
        assert_eq!(t.rows(), 2);
        assert!(
            t.warnings[0].starts_with("line 4: the last row has 3 of 4 fields"),
            "{:?}",
            t.warnings
        );
    }

    #[test]
    fn missing_channel_lists_the_channels() {
        let t = parse(COMMA).unwrap();
        let m = t.require("Acc_x", Path::new("log.txt")).unwrap_err().to_string();
        assert_eq!(
            m,
            "log.txt: no column \"Acc_x\"; the file has: \"x_m\", \"y_m\", \"psi_m\", \"Absolute Time\""
        );
    }

    #[test]
    fn a_data_row_as_header_is_refused() {
        let m = error(&COMMA.lines().skip(1).collect::<Vec<_>>().join("\n"));
        assert!(m.contains("line 1 is numbers, not a header row"), "{m}");
    }
}
