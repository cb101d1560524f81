//! The flight log `flight.csv` written by `sim fly` and `sim land` (DESIGN.md):
//! the columns `t,n,e,d,vn,ve,vd,roll,pitch,yaw,est_n,est_e,est_d,landed` — true state, then the
//! autopilot's estimate; NED metres about the helipad, m/s, radians, seconds; `landed` is 0/1 —
//! followed by any extra columns the writer was created with, in the order given.
//!
//! Extra columns are how other commands add what they know (setpoints, detections...):
//! ```
//! use touchdown::flightlog::{FlightLog, FlightSample, Value};
//! let mut log = FlightLog::new(&["sp_n", "mode"]).unwrap();
//! log.push(&FlightSample::default(), &[Value::Num(1.5), Value::Text("loiter")]).unwrap();
//! assert!(log.csv().starts_with("t,n,e,d,vn,ve,vd,roll,pitch,yaw,est_n,est_e,est_d,landed,sp_n,mode\n"));
//! ```
//! Numbers are written with Rust's shortest round-trip formatting, so the same flight gives the
//! same bytes and a reader recovers every f64 exactly; NaN is written as `nan`.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Result, bail};
use touchdown_sim::vehicle::SimVehicle;

/// The columns every flight log starts with, in order.
pub const BASE_COLUMNS: [&str; 14] =
    ["t", "n", "e", "d", "vn", "ve", "vd", "roll", "pitch", "yaw", "est_n", "est_e", "est_d", "landed"];

/// One row of the base columns.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct FlightSample {
    /// Time (s).
    pub t_s: f64,
    /// True position NED (m).
    pub p_ned_m: [f64; 3],
    /// True velocity NED (m/s).
    pub v_ned_mps: [f64; 3],
    /// True attitude: roll, pitch, yaw (rad, ZYX).
    pub attitude_rad: [f64; 3],
    /// The autopilot's estimated position NED (m).
    pub est_ned_m: [f64; 3],
    /// Whether the autopilot reports the vehicle landed.
    pub landed: bool,
}

impl FlightSample {
    /// The current sample of a simulated vehicle (truth and the flight stack's estimate).
    pub fn from_sim(v: &SimVehicle) -> Self {
        let t = v.truth();
        let e = v.estimate();
        Self {
            t_s: t.t_s,
            p_ned_m: [t.p_ned_m.x, t.p_ned_m.y, t.p_ned_m.z],
            v_ned_mps: [t.v_ned_mps.x, t.v_ned_mps.y, t.v_ned_mps.z],
            attitude_rad: [t.attitude.roll_rad, t.attitude.pitch_rad, t.attitude.yaw_rad],
            est_ned_m: [e.p_ned_m.x, e.p_ned_m.y, e.p_ned_m.z],
            landed: v.flight_stack().landed(),
        }
    }
}

/// A value of an extra column.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Value<'a> {
    /// A number (shortest round-trip formatting).
    Num(f64),
    /// An integer.
    Int(i64),
    /// A word (must not contain a comma, quote or line break).
    Text(&'a str),
}

/// A CSV flight log held in memory until written.
#[derive(Clone, Debug)]
pub struct FlightLog {
    extra: Vec<String>,
    csv: String,
    rows: usize,
}

fn valid_name(name: &str) -> bool {
    !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

impl FlightLog {
    /// A log with the base columns followed by `extra_columns` (ASCII letters, digits and `_`;
    /// no duplicates, none of the base names).
    pub fn new(extra_columns: &[&str]) -> Result<Self> {
        let mut header = BASE_COLUMNS.join(",");
        let mut extra = Vec::with_capacity(extra_columns.len());
        for &name in extra_columns {
            if !valid_name(name) {
                bail!("flight log column name {name:?} is not made of ASCII letters, digits and '_'");
            }
            if BASE_COLUMNS.contains(&name) || extra.iter().any(|e: &String| e == name) {
                bail!("flight log column {name:?} appears twice");
            }
            header.push(',');
            header.push_str(name);
            extra.push(name.to_string());
        }
        header.push('\n');
        Ok(Self { extra, csv: header, rows: 0 })
    }

    /// The extra column names.
    pub fn extra_columns(&self) -> &[String] {
        &self.extra
    }

    /// Appends a row; `extra` must give one value per extra column.
    pub fn push(&mut self, s: &FlightSample, extra: &[Value<'_>]) -> Result<()> {
        if extra.len() != self.extra.len() {
            bail!("flight log row has {} extra values for {} extra columns", extra.len(), self.extra.len());
        }
        for v in extra {
            if let Value::Text(t) = v
                && t.contains([',', '"', '\n', '\r'])
            {
                bail!("flight log text value {t:?} contains a CSV separator");
            }
        }
        let line = &mut self.csv;
        let nums = [
            s.t_s,
            s.p_ned_m[0],
            s.p_ned_m[1],
            s.p_ned_m[2],
            s.v_ned_mps[0],
            s.v_ned_mps[1],
            s.v_ned_mps[2],
            s.attitude_rad[0],
            s.attitude_rad[1],
            s.attitude_rad[2],
            s.est_ned_m[0],
            s.est_ned_m[1],
            s.est_ned_m[2],
        ];
        for x in nums {
            write_num(line, x);
            line.push(',');
        }
        line.push(if s.landed { '1' } else { '0' });
        for v in extra {
            line.push(',');
            match v {
                Value::Num(x) => write_num(line, *x),
                Value::Int(i) => {
                    let _ = write!(line, "{i}");
                }
                Value::Text(t) => line.push_str(t),
            }
        }
        line.push('\n');
        self.rows += 1;
        Ok(())
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rows
    }
    /// No rows yet.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }
    /// The CSV text so far (header included).
    pub fn csv(&self) -> &str {
        &self.csv
    }
    /// Writes the CSV atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::io::write_atomic(path, self.csv.as_bytes())
    }
}

fn write_num(out: &mut String, x: f64) {
    if x.is_nan() {
        out.push_str("nan");
    } else {
        // Display of f64 is the shortest representation that parses back to the same value
        let _ = write!(out, "{x}");
    }
}

#[cfg(test)]
#[allow(clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn numbers_round_trip_exactly() {
        let mut log = FlightLog::new(&[]).expect("log");
        let s = FlightSample { t_s: 0.1 + 0.2, p_ned_m: [1e-300, -3.5, f64::NAN], landed: true, ..Default::default() };
        log.push(&s, &[]).expect("push");
        let row = log.csv().lines().nth(1).expect("row");
        let cells: Vec<&str> = row.split(',').collect();
        assert_eq!(cells.len(), BASE_COLUMNS.len());
        assert_eq!(cells[0].parse::<f64>().expect("t").to_bits(), (0.1f64 + 0.2).to_bits());
        assert_eq!(cells[1].parse::<f64>().expect("n"), 1e-300);
        assert_eq!(cells[3], "nan");
        assert_eq!(cells[13], "1");
    }

    #[test]
    fn extra_columns_are_checked() {
        assert!(FlightLog::new(&["t"]).is_err());
        assert!(FlightLog::new(&["a", "a"]).is_err());
        assert!(FlightLog::new(&["a,b"]).is_err());
        let mut log = FlightLog::new(&["a", "b"]).expect("log");
        assert!(log.push(&FlightSample::default(), &[Value::Num(1.0)]).is_err());
        assert!(log.push(&FlightSample::default(), &[Value::Num(1.0), Value::Text("x,y")]).is_err());
        log.push(&FlightSample::default(), &[Value::Int(3), Value::Text("loiter")]).expect("push");
        assert!(log.csv().ends_with(",3,loiter\n"));
        assert_eq!(log.len(), 1);
    }
}
