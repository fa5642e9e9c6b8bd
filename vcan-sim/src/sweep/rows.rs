//! The per-run CSV (`runs.csv`): one row per run in index order, every value the run used and
//! what it gave. Numbers are written in Rust's shortest round-trip form, so a row read back is
//! the row written, bit for bit (which is what makes merged shards equal a whole run).

use std::io;
use std::path::Path;

use super::param::Param;
use super::run::{Metrics, Point, labels};

/// A CSV that is not a sweep's `runs.csv`.
#[derive(Debug, thiserror::Error)]
pub enum RowsError {
    /// Reading or writing failed.
    #[error("{path}: {source}")]
    Csv {
        /// The file.
        path: String,
        /// What failed.
        source: csv::Error,
    },
    /// A column is missing or a value does not parse.
    #[error("{path}, run row {row}: {message}")]
    Bad {
        /// The file.
        path: String,
        /// Row (1 = the first after the header).
        row: usize,
        /// What is wrong.
        message: String,
    },
}

/// Columns before the quantities.
pub const LEAD_COLUMNS: [&str; 8] = [
    "index",
    "cell",
    "rep",
    "seed",
    "integrator",
    "case",
    "mode",
    "injection",
];
/// Columns after the quantities: the run's metrics.
pub const METRIC_COLUMNS: [&str; 7] = [
    "stable",
    "touchdowns",
    "first_touchdown_s",
    "faults",
    "pp_um",
    "rms_um",
    "saturation_s",
];

/// The header of `runs.csv`.
pub fn header() -> Vec<&'static str> {
    LEAD_COLUMNS
        .iter()
        .copied()
        .chain(Param::ALL.iter().map(|i| i.key))
        .chain(METRIC_COLUMNS)
        .collect()
}

/// One run's row.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Run index.
    pub index: u64,
    /// Grid cell.
    pub cell: u64,
    /// What the run gave.
    pub metrics: Metrics,
    /// The row as written.
    pub fields: csv::StringRecord,
}

impl Row {
    /// The row of `point` with `metrics`.
    pub fn new(point: &Point, metrics: Metrics) -> Self {
        let mut f = csv::StringRecord::new();
        f.push_field(&point.index.to_string());
        f.push_field(&point.cell.to_string());
        f.push_field(&point.rep.to_string());
        f.push_field(&point.seed.to_string());
        for l in labels(point) {
            f.push_field(l);
        }
        for v in &point.values {
            f.push_field(&v.to_string());
        }
        let m = &metrics;
        f.push_field(&m.stable.to_string());
        f.push_field(&m.touchdowns.to_string());
        f.push_field(&m.first_touchdown_s.map_or(String::new(), |t| t.to_string()));
        f.push_field(&m.faults);
        f.push_field(&m.pp_um.to_string());
        f.push_field(&m.rms_um.to_string());
        f.push_field(&m.saturation_s.to_string());
        Self {
            index: point.index,
            cell: point.cell,
            metrics,
            fields: f,
        }
    }

    fn parse(fields: csv::StringRecord) -> Result<Self, String> {
        let n = header().len();
        if fields.len() != n {
            return Err(format!("{} columns, expected {n}", fields.len()));
        }
        let m0 = LEAD_COLUMNS.len() + Param::COUNT;
        let get = |k: usize| &fields[k];
        fn num<T: std::str::FromStr>(s: &str, what: &str) -> Result<T, String> {
            s.parse()
                .map_err(|_| format!("{what} = `{s}` does not parse"))
        }
        let metrics = Metrics {
            stable: num(get(m0), "stable")?,
            touchdowns: num(get(m0 + 1), "touchdowns")?,
            first_touchdown_s: match get(m0 + 2) {
                "" => None,
                s => Some(num(s, "first_touchdown_s")?),
            },
            faults: get(m0 + 3).to_owned(),
            pp_um: num(get(m0 + 4), "pp_um")?,
            rms_um: num(get(m0 + 5), "rms_um")?,
            saturation_s: num(get(m0 + 6), "saturation_s")?,
        };
        Ok(Self {
            index: num(get(0), "index")?,
            cell: num(get(1), "cell")?,
            metrics,
            fields,
        })
    }
}

/// Write `rows` (in the order given) as `runs.csv` to `path`.
pub fn write(path: &Path, rows: &[Row]) -> Result<(), RowsError> {
    let err = |source| RowsError::Csv {
        path: path.display().to_string(),
        source,
    };
    let mut w = csv::Writer::from_path(path).map_err(err)?;
    w.write_record(header()).map_err(err)?;
    for r in rows {
        w.write_record(&r.fields).map_err(err)?;
    }
    w.flush().map_err(|e| err(e.into()))
}

/// Read a `runs.csv`.
pub fn read(path: &Path) -> Result<Vec<Row>, RowsError> {
    let shown = path.display().to_string();
    let err = |source| RowsError::Csv {
        path: shown.clone(),
        source,
    };
    let mut r = csv::Reader::from_path(path).map_err(err)?;
    let head = r.headers().map_err(err)?.clone();
    if head.iter().ne(header()) {
        return Err(RowsError::Bad {
            path: shown,
            row: 0,
            message: "the header is not that of a sweep's runs.csv (made by another version?)"
                .into(),
        });
    }
    let mut rows = Vec::new();
    for (k, rec) in r.records().enumerate() {
        let rec = rec.map_err(err)?;
        rows.push(Row::parse(rec).map_err(|message| RowsError::Bad {
            path: shown.clone(),
            row: k + 1,
            message,
        })?);
    }
    Ok(rows)
}

/// Write `rows` into a string (tests, and the byte comparisons they make).
pub fn to_string(rows: &[Row]) -> io::Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header())?;
    for r in rows {
        w.write_record(&r.fields)?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| io::Error::other(e.to_string()))?;
    String::from_utf8(bytes).map_err(io::Error::other)
}
