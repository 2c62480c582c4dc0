//! The columnar [`Table`] that the text readers return, and a reader for whatever delimited text a
//! lab exports (CSV, semicolon files from a spreadsheet in a decimal-comma locale, tab-separated
//! logs).
//!
//! The line, field and number helpers here are shared with the Qualisys and VeriStand readers, so
//! the three agree on line endings (CRLF or LF), trailing delimiters, empty fields and the policy
//! for a row cut short:
//!
//! * A row with more fields than the header is an error, unless the one extra field is empty (a
//!   trailing delimiter, as QTM and many loggers write).
//! * A row with fewer fields than the header is an error in the middle of the file. On the last
//!   row it is what a logger leaves when it stops mid-write: the row is not used and a warning
//!   says so. The same holds for a last row without line ending that lacks the trailing delimiter
//!   every row of the file carries (its last field may be cut).
//! * An empty numeric field reads as NaN and is counted in a warning; text where a number belongs
//!   is an error naming the line and the column.

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use super::error::{ConvertError, Result};

/// Seconds from the LabVIEW epoch, 1904-01-01 00:00:00 UTC, to the Unix epoch.
pub const LABVIEW_EPOCH_OFFSET_S: i64 = 2_082_844_800;

/// A table of numeric columns as read from a text log.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// Column names in file order.
    pub columns: Vec<String>,
    /// One vector per column, each as long as the table has rows. Empty fields are NaN.
    pub values: Vec<Vec<f64>>,
    /// Time of each row in ns since the Unix epoch, read exactly from the time column's decimal
    /// text (the time column's `f64` copy in `values` is rounded to about 0.5 µs at today's LabVIEW
    /// times). `None` where the file has no time column or none was named.
    pub time_ns: Option<Vec<i64>>,
    /// Things worth telling the user that did not stop the read (dropped last row, empty fields).
    pub warnings: Vec<String>,
}

impl Table {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.values.first().map_or(0, Vec::len)
    }

    /// Index of the column named `name` (exact match).
    pub fn column_index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// The values of the column named `name`.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.column_index(name).map(|i| self.values[i].as_slice())
    }

    /// The values of the column named `name`, or an error for `path` that lists the columns the
    /// file has.
    pub fn require(&self, name: &str, path: &Path) -> Result<&[f64]> {
        self.column(name)
            .ok_or_else(|| missing_column(path, name, &self.columns))
    }
}

/// Most columns a missing-column error lists.
const LISTED_COLUMNS: usize = 50;
/// Most characters of one column name a missing-column error quotes: a header row read with the
/// wrong separator is one name as long as the row (hundreds of kB in a damaged file).
const LISTED_NAME_CHARS: usize = 64;

/// The error for a named column the file lacks, listing the columns it has (the first
/// [`LISTED_COLUMNS`] of a wider file). Names are quoted with escapes (a TDMS channel or a rig's
/// column may hold a line break), so the message stays one line.
pub(crate) fn missing_column(path: &Path, name: &str, columns: &[String]) -> ConvertError {
    let available = if columns.is_empty() {
        "no columns".to_string()
    } else {
        let mut listed = columns
            .iter()
            .take(LISTED_COLUMNS)
            .map(|c| listed_name(c))
            .collect::<Vec<_>>()
            .join(", ");
        if columns.len() > LISTED_COLUMNS {
            listed.push_str(&format!(", … ({} columns in all)", columns.len()));
        }
        listed
    };
    ConvertError::Format {
        path: path.to_path_buf(),
        problem: format!("no column {name:?}; the file has: {available}"),
    }
}

/// A column name quoted with escapes, its first [`LISTED_NAME_CHARS`] characters when longer.
fn listed_name(name: &str) -> String {
    let chars = name.chars().count();
    if chars <= LISTED_NAME_CHARS {
        return format!("{name:?}");
    }
    let head: String = name.chars().take(LISTED_NAME_CHARS).collect();
    format!("{head:?}… ({chars} characters)")
}

/// Field separator of a delimited file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Delimiter {
    /// Take tab, else semicolon, else comma, whichever the header row contains (comma only with
    /// decimal points).
    #[default]
    Auto,
    /// Tab (`\t`), as VeriStand and QTM write.
    Tab,
    /// Comma (`,`); not with decimal commas.
    Comma,
    /// Semicolon (`;`), as spreadsheets write in a decimal-comma locale.
    Semicolon,
}

impl Delimiter {
    /// The separator character, `None` for [`Delimiter::Auto`].
    pub fn char(self) -> Option<char> {
        match self {
            Delimiter::Auto => None,
            Delimiter::Tab => Some('\t'),
            Delimiter::Comma => Some(','),
            Delimiter::Semicolon => Some(';'),
        }
    }
}

/// Decimal separator of the numbers in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DecimalSeparator {
    /// `3.5`
    #[default]
    Point,
    /// `3,5`, as written by software in a Norwegian, German or Swedish locale.
    Comma,
}

impl DecimalSeparator {
    /// The separator character.
    pub fn char(self) -> char {
        match self {
            DecimalSeparator::Point => '.',
            DecimalSeparator::Comma => ',',
        }
    }
}

/// Unit of a time column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeUnit {
    /// Seconds \[s\] (`s`).
    Seconds,
    /// Milliseconds \[ms\] (`ms`).
    Milliseconds,
    /// Microseconds \[µs\] (`us`).
    Microseconds,
    /// Nanoseconds \[ns\] (`ns`).
    Nanoseconds,
}

impl TimeUnit {
    /// Power of ten from this unit to nanoseconds.
    fn ns_exponent(self) -> i64 {
        match self {
            TimeUnit::Seconds => 9,
            TimeUnit::Milliseconds => 6,
            TimeUnit::Microseconds => 3,
            TimeUnit::Nanoseconds => 0,
        }
    }
}

/// Origin of a time column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Epoch {
    /// 1970-01-01 00:00:00 UTC.
    Unix,
    /// 1904-01-01 00:00:00 UTC, LabVIEW's and so NI VeriStand's and TDMS's.
    LabView1904,
}

impl Epoch {
    /// Seconds from this epoch to the Unix epoch.
    fn seconds_before_unix(self) -> i64 {
        match self {
            Epoch::Unix => 0,
            Epoch::LabView1904 => LABVIEW_EPOCH_OFFSET_S,
        }
    }
}

/// A column that holds the time of each row.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TimeColumn {
    /// The column's header name (exact match).
    pub name: String,
    /// Unit of its numbers.
    pub unit: TimeUnit,
    /// The time its zero stands for.
    pub epoch: Epoch,
}

/// How to read a delimited text file.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct TableOptions {
    /// Field separator (default [`Delimiter::Auto`]).
    pub delimiter: Delimiter,
    /// Decimal separator of the numbers, times included (default [`DecimalSeparator::Point`]).
    pub decimal: DecimalSeparator,
    /// Lines starting with this (after leading blanks) are skipped, before and after the header.
    pub comment_prefix: Option<String>,
    /// Number of lines before the header row (0: the first line is the header). Blank and comment
    /// lines after these are skipped too.
    pub header_line: usize,
    /// The column to read into [`Table::time_ns`].
    pub time: Option<TimeColumn>,
}

/// One line of a text file.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Line<'a> {
    /// 1-based line number.
    pub number: usize,
    /// The line without its `\n` or `\r\n`.
    pub text: &'a str,
    /// Whether a line ending follows (false only for a last line cut short or written without
    /// one).
    pub terminated: bool,
}

/// The lines of `text`, CRLF or LF.
pub(crate) fn lines(text: &str) -> Vec<Line<'_>> {
    let mut out = Vec::new();
    let mut rest = text;
    let mut number = 1;
    while !rest.is_empty() {
        let (raw, terminated, next) = match rest.find('\n') {
            Some(i) => (&rest[..i], true, &rest[i + 1..]),
            None => (rest, false, ""),
        };
        let text = raw.strip_suffix('\r').unwrap_or(raw);
        out.push(Line {
            number,
            text,
            terminated,
        });
        number += 1;
        rest = next;
    }
    out
}

/// The text of a file's bytes: UTF-8 without a byte-order mark, or, where the bytes are not UTF-8,
/// Latin-1 (what Windows lab PCs write for names such as `°`).
pub fn decode_text(bytes: &[u8]) -> Cow<'_, str> {
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    match std::str::from_utf8(bytes) {
        Ok(text) => Cow::Borrowed(text),
        Err(_) => Cow::Owned(bytes.iter().map(|&b| char::from(b)).collect()),
    }
}

/// Reads the file at `path` into text with [`decode_text`].
pub(crate) fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|source| ConvertError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(decode_text(&bytes).into_owned())
}

/// A field error at `line`, `column`.
pub(crate) fn field_error(
    path: &Path,
    line: usize,
    column: &str,
    problem: impl Into<String>,
) -> ConvertError {
    ConvertError::Field {
        path: PathBuf::from(path),
        line,
        column: column.to_string(),
        problem: problem.into(),
    }
}

/// A whole-file error.
pub(crate) fn format_error(path: &Path, problem: impl Into<String>) -> ConvertError {
    ConvertError::Format {
        path: PathBuf::from(path),
        problem: problem.into(),
    }
}

/// The fields of a header row: a trailing delimiter is dropped; an empty name elsewhere is an
/// error, and so, where `unique`, is a name used twice. Returns the names and whether the row ended
/// with the delimiter.
pub(crate) fn header_names(
    line: &Line<'_>,
    delimiter: char,
    unique: bool,
    path: &Path,
) -> Result<(Vec<String>, bool)> {
    let mut fields: Vec<&str> = line.text.split(delimiter).collect();
    let trailing = fields.len() > 1 && fields.last().is_some_and(|f| f.trim().is_empty());
    if trailing {
        fields.pop();
    }
    let mut names: Vec<String> = Vec::with_capacity(fields.len());
    // A set, not a scan of the names so far: a row of 10⁵ columns must not take 10¹⁰ steps.
    let mut seen = std::collections::HashSet::with_capacity(if unique { fields.len() } else { 0 });
    for (i, field) in fields.iter().enumerate() {
        let name = field.trim();
        if name.is_empty() {
            return Err(field_error(
                path,
                line.number,
                &(i + 1).to_string(),
                "empty column name",
            ));
        }
        if unique && !seen.insert(name) {
            return Err(field_error(path, line.number, name, "column name used twice"));
        }
        names.push(name.to_string());
    }
    Ok((names, trailing))
}

/// A data row split against a header of `names`.
pub(crate) enum Row<'a> {
    /// Exactly one field per column.
    Complete(Vec<&'a str>),
    /// The last row, cut short; the string is the warning.
    Truncated(String),
}

/// How a data row is checked against its header.
pub(crate) struct RowRules<'n> {
    pub delimiter: char,
    /// Column names for messages.
    pub names: &'n [String],
    /// Whether the header row ended with a delimiter (every row then should).
    pub trailing_delimiter: bool,
}

impl RowRules<'_> {
    /// Splits `line` into one field per column, applying the module's policy on extra, missing
    /// and cut fields. `is_last` says whether no data row follows.
    pub fn split<'a>(&self, line: &Line<'a>, is_last: bool, path: &Path) -> Result<Row<'a>> {
        let n = self.names.len();
        let mut fields: Vec<&'a str> = line.text.split(self.delimiter).collect();
        let ended_with_delimiter = fields.len() > n && fields.last().is_some_and(|f| f.trim().is_empty());
        if ended_with_delimiter {
            fields.pop();
        }
        if fields.len() > n {
            return Err(field_error(
                path,
                line.number,
                &(n + 1).to_string(),
                format!("{} fields, the header has {n} columns", fields.len()),
            ));
        }
        if fields.len() < n {
            if is_last {
                return Ok(Row::Truncated(format!(
                    "line {}: the last row has {} of {n} fields (the file ends mid-row); row not used",
                    line.number,
                    fields.len()
                )));
            }
            return Err(field_error(
                path,
                line.number,
                &self.names[fields.len()],
                format!("row ends after {} of {n} fields", fields.len()),
            ));
        }
        if is_last && !line.terminated && self.trailing_delimiter && !ended_with_delimiter {
            return Ok(Row::Truncated(format!(
                "line {}: the last row lacks the line ending and the trailing delimiter every row has \
                 (the file ends mid-row); row not used",
                line.number
            )));
        }
        Ok(Row::Complete(fields))
    }
}

/// Parses a numeric field: `Ok(None)` for an empty field; `NaN`, `Inf` and exponents are accepted.
/// A field with the other decimal separator is an error rather than a silent misread.
pub(crate) fn parse_number(
    field: &str,
    decimal: DecimalSeparator,
) -> std::result::Result<Option<f64>, String> {
    let text = field.trim();
    if text.is_empty() {
        return Ok(None);
    }
    let normalised: Cow<'_, str> = match decimal {
        DecimalSeparator::Point => {
            if text.contains(',') {
                return Err(format!(
                    "\"{text}\" has a decimal comma; this file uses decimal points"
                ));
            }
            Cow::Borrowed(text)
        }
        DecimalSeparator::Comma => {
            if text.contains('.') {
                return Err(format!(
                    "\"{text}\" has a decimal point; this file uses decimal commas"
                ));
            }
            Cow::Owned(text.replace(',', "."))
        }
    };
    normalised
        .parse::<f64>()
        .map(Some)
        .map_err(|_| format!("\"{text}\" is not a number"))
}

/// The integer nearest to the decimal `text` times 10^`scale`, exactly (no floating point): the
/// digits are read as a string, the decimal point moved by `scale` and any exponent, and the rest
/// rounded half away from zero.
pub(crate) fn scaled_decimal(text: &str, decimal: char, scale: i64) -> std::result::Result<i128, String> {
    let not_time = || format!("\"{text}\" is not a time");
    let t = text.trim();
    let (negative, unsigned) = match t.as_bytes().first() {
        Some(b'-') => (true, &t[1..]),
        Some(b'+') => (false, &t[1..]),
        _ => (false, t),
    };
    let (mantissa, exponent) = match unsigned.find(['e', 'E']) {
        Some(i) => {
            let e: i64 = unsigned[i + 1..].parse().map_err(|_| not_time())?;
            (&unsigned[..i], e)
        }
        None => (unsigned, 0),
    };
    let (int_part, frac_part) = match mantissa.find(decimal) {
        Some(i) => (&mantissa[..i], &mantissa[i + decimal.len_utf8()..]),
        None => (mantissa, ""),
    };
    let all_digits = |s: &str| s.bytes().all(|b| b.is_ascii_digit());
    if int_part.len() + frac_part.len() == 0 || !all_digits(int_part) || !all_digits(frac_part) {
        return Err(not_time());
    }
    if exponent.abs() > 1000 {
        return Err(format!("\"{text}\" is out of range"));
    }
    let digits: Vec<u8> = int_part
        .bytes()
        .chain(frac_part.bytes())
        .map(|b| b - b'0')
        .collect();
    // Position of the decimal point in `digits` after scaling.
    let point = int_part.len() as i64 + exponent + scale;
    let out_of_range = || format!("\"{text}\" is out of range");
    let mut value: i128 = 0;
    for i in 0..point.max(0) {
        let digit = usize::try_from(i)
            .ok()
            .and_then(|i| digits.get(i))
            .copied()
            .unwrap_or(0);
        value = value
            .checked_mul(10)
            .and_then(|v| v.checked_add(i128::from(digit)))
            .ok_or_else(out_of_range)?;
    }
    let rounding = usize::try_from(point)
        .ok()
        .and_then(|i| digits.get(i))
        .copied()
        .unwrap_or(0);
    if rounding >= 5 {
        value = value.checked_add(1).ok_or_else(out_of_range)?;
    }
    Ok(if negative { -value } else { value })
}

/// Time of a field in ns since the Unix epoch, read exactly from its decimal text.
pub(crate) fn parse_time_ns(
    field: &str,
    decimal: DecimalSeparator,
    unit: TimeUnit,
    epoch: Epoch,
) -> std::result::Result<i64, String> {
    if field.trim().is_empty() {
        return Err("empty time field".to_string());
    }
    let since_epoch = scaled_decimal(field, decimal.char(), unit.ns_exponent())?;
    let unix = since_epoch - i128::from(epoch.seconds_before_unix()) * 1_000_000_000;
    i64::try_from(unix).map_err(|_| format!("\"{}\" is beyond the range of i64 nanoseconds", field.trim()))
}

/// The delimiter to use for a file whose header row is `header`.
fn resolve_delimiter(options: &TableOptions, header: &Line<'_>, path: &Path) -> Result<char> {
    let comma_decimals = options.decimal == DecimalSeparator::Comma;
    if let Some(c) = options.delimiter.char() {
        if c == ',' && comma_decimals {
            return Err(format_error(
                path,
                "with decimal commas the delimiter cannot be a comma",
            ));
        }
        return Ok(c);
    }
    let candidates: &[char] = if comma_decimals {
        &['\t', ';']
    } else {
        &['\t', ';', ',']
    };
    Ok(candidates
        .iter()
        .copied()
        .find(|c| header.text.contains(*c))
        .unwrap_or('\t'))
}

/// An error if every field of the header row is a number: the header row is then data, and the
/// header row or skip count is wrong.
pub(crate) fn reject_numeric_header(names: &[String], line: &Line<'_>, path: &Path) -> Result<()> {
    let numeric = |n: &String| {
        parse_number(n, DecimalSeparator::Point).is_ok_and(|v| v.is_some())
            || parse_number(n, DecimalSeparator::Comma).is_ok_and(|v| v.is_some())
    };
    if !names.is_empty() && names.iter().all(numeric) {
        return Err(format_error(
            path,
            format!(
                "line {} is numbers, not a header row of column names (set the header row or the lines to skip)",
                line.number
            ),
        ));
    }
    Ok(())
}

/// Whether `line` is blank or a comment.
fn skippable(line: &Line<'_>, comment: Option<&str>) -> bool {
    let t = line.text.trim();
    t.is_empty() || comment.is_some_and(|c| !c.is_empty() && t.starts_with(c))
}

/// Reads delimited text into a [`Table`]; `path` is used only in messages.
pub fn parse_table(text: &str, path: &Path, options: &TableOptions) -> Result<Table> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let all = lines(text);
    let comment = options.comment_prefix.as_deref();
    let mut rest = all
        .iter()
        .skip(options.header_line)
        .filter(|l| !skippable(l, comment));
    let header = rest
        .next()
        .ok_or_else(|| format_error(path, format!("no header row (the file has {} lines)", all.len())))?;
    let delimiter = resolve_delimiter(options, header, path)?;
    let (names, trailing_delimiter) = header_names(header, delimiter, true, path)?;
    reject_numeric_header(&names, header, path)?;
    let data: Vec<&Line<'_>> = rest.collect();
    let time = match &options.time {
        Some(t) => {
            let i = names
                .iter()
                .position(|n| *n == t.name)
                .ok_or_else(|| missing_column(path, &t.name, &names))?;
            Some((i, t))
        }
        None => None,
    };
    let rules = RowRules {
        delimiter,
        names: &names,
        trailing_delimiter,
    };
    let mut values: Vec<Vec<f64>> = vec![Vec::with_capacity(data.len()); names.len()];
    let mut time_ns = time.map(|_| Vec::with_capacity(data.len()));
    let mut empty = vec![0usize; names.len()];
    let mut warnings = Vec::new();
    for (k, line) in data.iter().enumerate() {
        let fields = match rules.split(line, k + 1 == data.len(), path)? {
            Row::Complete(fields) => fields,
            Row::Truncated(warning) => {
                warnings.push(warning);
                continue;
            }
        };
        for (c, field) in fields.iter().enumerate() {
            let value = parse_number(field, options.decimal)
                .map_err(|p| field_error(path, line.number, &names[c], p))?;
            if value.is_none() {
                empty[c] += 1;
            }
            values[c].push(value.unwrap_or(f64::NAN));
        }
        if let (Some((i, t)), Some(out)) = (time, time_ns.as_mut()) {
            let ns = parse_time_ns(fields[i], options.decimal, t.unit, t.epoch)
                .map_err(|p| field_error(path, line.number, &names[i], p))?;
            out.push(ns);
        }
    }
    for (name, count) in names.iter().zip(&empty).filter(|(_, c)| **c > 0) {
        warnings.push(format!("column \"{name}\": {count} empty fields read as NaN"));
    }
    if let Some(t) = &time_ns {
        warnings.extend(time_order_warning(t));
    }
    Ok(Table {
        columns: names,
        values,
        time_ns,
        warnings,
    })
}

/// A warning if the times do not increase strictly: how many steps go back or repeat.
pub(crate) fn time_order_warning(time_ns: &[i64]) -> Option<String> {
    let back = time_ns.windows(2).filter(|w| w[1] < w[0]).count();
    let repeated = time_ns.windows(2).filter(|w| w[1] == w[0]).count();
    (back + repeated > 0).then(|| format!("time goes back {back} times and repeats {repeated} times"))
}

/// Reads the delimited text file at `path` into a [`Table`].
pub fn read_table_file(path: &Path, options: &TableOptions) -> Result<Table> {
    parse_table(&read_text(path)?, path, options)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path() -> &'static Path {
        Path::new("lab.csv")
    }

    fn read(text: &str, options: &TableOptions) -> Result<Table> {
        parse_table(text, path(), options)
    }

    fn message(result: Result<Table>) -> String {
        result.expect_err("an error").to_string()
    }

    #[test]
    fn lines_split_crlf_and_lf_and_mark_the_unterminated_last() {
        let l = lines("a\r\nb\nc");
        let texts: Vec<_> = l.iter().map(|l| (l.number, l.text, l.terminated)).collect();
        assert_eq!(texts, vec![(1, "a", true), (2, "b", true), (3, "c", false)]);
        assert!(lines("").is_empty());
        assert_eq!(lines("a\n").len(), 1);
    }

    #[test]
    fn auto_delimiter_comma_with_points() {
        let t = read("t,x\n0.5,1e3\n1.5,-2\n", &TableOptions::default()).unwrap();
        assert_eq!(t.columns, ["t", "x"]);
        assert_eq!(t.column("x").unwrap(), &[1000.0, -2.0]);
        assert_eq!(t.rows(), 2);
        assert!(t.warnings.is_empty());
    }

    #[test]
    fn semicolon_and_decimal_comma_crlf() {
        let options = TableOptions {
            decimal: DecimalSeparator::Comma,
            ..Default::default()
        };
        let t = read("t;x\r\n0,5;3,25\r\n1,0;-0,5\r\n", &options).unwrap();
        assert_eq!(t.column("t").unwrap(), &[0.5, 1.0]);
        assert_eq!(t.column("x").unwrap(), &[3.25, -0.5]);
    }

    #[test]
    fn comma_delimiter_with_decimal_comma_is_refused() {
        let options = TableOptions {
            decimal: DecimalSeparator::Comma,
            delimiter: Delimiter::Comma,
            ..Default::default()
        };
        assert!(message(read("a,b\n1,2\n", &options)).contains("delimiter cannot be a comma"));
    }

    #[test]
    fn comments_skip_rows_and_trailing_tab() {
        let text = "exported by rig 3\nsecond preamble line\n# comment\ntime\tz\t\n\
                    # mid comment\n0\t1.5\t\n\n1\t2.5\t\n";
        let options = TableOptions {
            comment_prefix: Some("#".into()),
            header_line: 2,
            ..Default::default()
        };
        let t = read(text, &options).unwrap();
        assert_eq!(t.columns, ["time", "z"]);
        assert_eq!(t.column("z").unwrap(), &[1.5, 2.5]);
    }

    #[test]
    fn empty_fields_are_nan_and_counted() {
        let t = read("a\tb\n1\t\n\t2\n3\t4\n", &TableOptions::default()).unwrap();
        assert!(t.column("b").unwrap()[0].is_nan());
        assert!(t.column("a").unwrap()[1].is_nan());
        assert_eq!(t.warnings.len(), 2, "{:?}", t.warnings);
        assert!(t.warnings[0].contains("\"a\": 1 empty"));
    }

    #[test]
    fn text_in_a_number_field_names_line_and_column() {
        let m = message(read("a\tb\n1\t2\n3\tabc\n", &TableOptions::default()));
        assert_eq!(m, "lab.csv: line 3, column b: \"abc\" is not a number");
    }

    #[test]
    fn the_other_decimal_separator_is_an_error() {
        let m = message(read("a\tb\n1\t2,5\n", &TableOptions::default()));
        assert!(
            m.contains("line 2, column b:") && m.contains("decimal comma"),
            "{m}"
        );
        let options = TableOptions {
            decimal: DecimalSeparator::Comma,
            ..Default::default()
        };
        let m = message(read("a\tb\n1\t2.5\n", &options));
        assert!(
            m.contains("line 2, column b:") && m.contains("decimal point"),
            "{m}"
        );
    }

    #[test]
    fn too_many_fields_is_an_error() {
        let m = message(read("a\tb\n1\t2\t3\n4\t5\n", &TableOptions::default()));
        assert_eq!(m, "lab.csv: line 2, column 3: 3 fields, the header has 2 columns");
    }

    #[test]
    fn short_row_in_the_middle_is_an_error() {
        let m = message(read("a\tb\tc\n1\t2\n4\t5\t6\n", &TableOptions::default()));
        assert_eq!(m, "lab.csv: line 2, column c: row ends after 2 of 3 fields");
    }

    #[test]
    fn short_last_row_is_dropped_with_a_warning() {
        let t = read("a\tb\tc\n1\t2\t3\n4\t5", &TableOptions::default()).unwrap();
        assert_eq!(t.rows(), 1);
        assert_eq!(t.warnings.len(), 1);
        assert!(
            t.warnings[0].starts_with("line 3: the last row has 2 of 3 fields"),
            "{:?}",
            t.warnings
        );
    }

    #[test]
    fn last_row_cut_before_its_trailing_tab_is_dropped() {
        let t = read("a\tb\t\n1\t2\t\n3\t4", &TableOptions::default()).unwrap();
        assert_eq!(t.column("b").unwrap(), &[2.0]);
        assert!(
            t.warnings[0].contains("lacks the line ending"),
            "{:?}",
            t.warnings
        );
        // The same row with its trailing tab is complete, line ending or not.
        let t = read("a\tb\t\n1\t2\t\n3\t4\t", &TableOptions::default()).unwrap();
        assert_eq!(t.column("b").unwrap(), &[2.0, 4.0]);
        assert!(t.warnings.is_empty());
    }

    #[test]
    fn header_problems() {
        let m = message(read("a\t\tc\n1\t2\t3\n", &TableOptions::default()));
        assert_eq!(m, "lab.csv: line 1, column 2: empty column name");
        let m = message(read("a\ta\n1\t2\n", &TableOptions::default()));
        assert_eq!(m, "lab.csv: line 1, column a: column name used twice");
        let m = message(read("1\t2\n3\t4\n", &TableOptions::default()));
        assert!(m.contains("line 1 is numbers, not a header row"), "{m}");
        let m = message(read("\n\n", &TableOptions::default()));
        assert!(m.contains("no header row"), "{m}");
    }

    #[test]
    fn require_lists_the_columns() {
        let t = read("x_m\ty_m\n1\t2\n", &TableOptions::default()).unwrap();
        assert_eq!(t.require("y_m", path()).unwrap(), &[2.0]);
        let m = t.require("Acc_x", path()).unwrap_err().to_string();
        assert_eq!(m, "lab.csv: no column \"Acc_x\"; the file has: \"x_m\", \"y_m\"");
        // A header read with the wrong separator is one name as long as the row: quoted in part.
        let row = (0..40_000).map(|k| format!("c{k}")).collect::<Vec<_>>().join(";");
        let t = read(
            &format!("{row}\n1\n"),
            &TableOptions {
                delimiter: Delimiter::Comma,
                ..TableOptions::default()
            },
        )
        .unwrap();
        let m = t.require("time_ns", path()).unwrap_err().to_string();
        assert!(
            m.len() < 200 && m.contains(&format!("({} characters)", row.len())),
            "{m}"
        );
    }

    #[test]
    fn time_column_units_and_epochs() {
        let options = |unit, epoch| TableOptions {
            time: Some(TimeColumn {
                name: "t".into(),
                unit,
                epoch,
            }),
            ..Default::default()
        };
        let t = read(
            "t\tv\n1500537777.280021\t1\n",
            &options(TimeUnit::Seconds, Epoch::Unix),
        )
        .unwrap();
        assert_eq!(t.time_ns.unwrap(), [1_500_537_777_280_021_000]);
        let t = read(
            "t\tv\n1500537777280.5\t1\n",
            &options(TimeUnit::Milliseconds, Epoch::Unix),
        )
        .unwrap();
        assert_eq!(t.time_ns.unwrap(), [1_500_537_777_280_500_000]);
        let t = read(
            "t\tv\n1500537777280021123\t1\n",
            &options(TimeUnit::Nanoseconds, Epoch::Unix),
        )
        .unwrap();
        assert_eq!(t.time_ns.unwrap(), [1_500_537_777_280_021_123]);
        let t = read(
            "t\tv\n3583382577.280021\t1\n",
            &options(TimeUnit::Seconds, Epoch::LabView1904),
        )
        .unwrap();
        assert_eq!(t.time_ns.unwrap(), [1_500_537_777_280_021_000]);
        let m = message(read("a\tv\n1\t2\n", &options(TimeUnit::Seconds, Epoch::Unix)));
        assert!(m.contains("no column \"t\"; the file has: \"a\", \"v\""), "{m}");
        let m = message(read("t\tv\n\t2\n", &options(TimeUnit::Seconds, Epoch::Unix)));
        assert_eq!(m, "lab.csv: line 2, column t: empty time field");
    }

    #[test]
    fn time_going_back_is_a_warning() {
        let options = TableOptions {
            time: Some(TimeColumn {
                name: "t".into(),
                unit: TimeUnit::Seconds,
                epoch: Epoch::Unix,
            }),
            ..Default::default()
        };
        let t = read("t\n1\n2\n2\n1\n", &options).unwrap();
        assert_eq!(t.warnings, ["time goes back 1 times and repeats 1 times"]);
    }

    #[test]
    fn scaled_decimal_is_exact_and_rounds() {
        assert_eq!(
            scaled_decimal("3583382577,280021", ',', 9),
            Ok(3_583_382_577_280_021_000)
        );
        assert_eq!(scaled_decimal("0.0000000015", '.', 9), Ok(2));
        assert_eq!(scaled_decimal("0.0000000014", '.', 9), Ok(1));
        assert_eq!(scaled_decimal("-1.5", '.', 0), Ok(-2));
        assert_eq!(scaled_decimal("1.5e3", '.', 0), Ok(1500));
        assert_eq!(scaled_decimal("15e-1", '.', 0), Ok(2));
        assert_eq!(scaled_decimal(".25", '.', 2), Ok(25));
        assert_eq!(scaled_decimal("7", '.', 3), Ok(7000));
        assert!(scaled_decimal("1e999", '.', 9).is_err());
        assert!(scaled_decimal("1e99999", '.', 9).is_err());
        assert!(scaled_decimal("12:30", '.', 9).is_err());
        assert!(scaled_decimal("", '.', 9).is_err());
        assert!(scaled_decimal("-", '.', 9).is_err());
        assert!(scaled_decimal(".", '.', 9).is_err());
    }

    #[test]
    fn numbers_accept_nan_inf_and_exponents() {
        assert!(parse_number("NaN", DecimalSeparator::Point)
            .unwrap()
            .unwrap()
            .is_nan());
        assert_eq!(
            parse_number("-Inf", DecimalSeparator::Comma).unwrap(),
            Some(f64::NEG_INFINITY)
        );
        assert_eq!(
            parse_number(" 1,5E-3 ", DecimalSeparator::Comma).unwrap(),
            Some(0.0015)
        );
        assert_eq!(parse_number("  ", DecimalSeparator::Point).unwrap(), None);
        assert!(parse_number("1,2,3", DecimalSeparator::Comma).is_err());
    }

    #[test]
    fn latin1_bytes_decode() {
        assert_eq!(decode_text(b"\xEF\xBB\xBFa\tb"), "a\tb");
        assert_eq!(decode_text(b"angle \xB0"), "angle \u{b0}");
    }
}
