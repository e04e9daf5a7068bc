//! The one vocabulary of a recorded control tick: what the runner records,
//! storage keeps, the REST API serves (as columns or CSV), the live stream
//! sends and the browser draws. Field names carry their units; a 3-D path's
//! second normal axis is the `…2…` column.

use serde::{Deserialize, Serialize};

use crate::config::MAX_AXES as AXES;

/// `values` (one per axis, at most [`MAX_AXES`](crate::config::MAX_AXES))
/// as a fixed array, zero beyond them: two loads, where a copy into a
/// slice of the same length is a call to `memcpy`.
#[inline]
pub fn axes_array(values: &[f64]) -> [f64; AXES] {
    std::array::from_fn(|i| values.get(i).copied().unwrap_or(0.0))
}

/// Copies the per-axis values `src` into `dst` (as many as both have),
/// unrolled over the most axes there are rather than a call to `memcpy`.
#[inline]
pub fn copy_axes(dst: &mut [f64], src: &[f64]) {
    for i in 0..AXES {
        if let (Some(d), Some(s)) = (dst.get_mut(i), src.get(i)) {
            *d = *s;
        }
    }
}

/// One tick of a trial, as stored and streamed. Serialised with the names of
/// [`TrialSample::COLUMNS`] (`x_m`, `x2_m`, …), one number each.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(from = "SampleRow")]
pub struct TrialSample {
    /// Time since the trial began on the robot's clock (s).
    pub t_s: f64,
    /// Progress along the path (m).
    pub s_m: f64,
    /// `v = ds/dt` (m/s).
    pub speed_m_s: f64,
    /// Offset from the nominal path along each normal (m).
    pub position_m: [f64; AXES],
    /// Its rate (m/s).
    pub velocity_m_s: [f64; AXES],
    /// Measured force along each normal (N).
    pub force_n: [f64; AXES],
    /// Reference offset commanded along each normal (m).
    pub reference_m: [f64; AXES],
    /// The force error along each normal as the controller acted on it
    /// (N): for the learner eq. (21)'s `ef`, `f − fd(s)` less the tare's
    /// bias and within the dead band (0 while taring). The headline force
    /// figure; `force_n` is the measurement beside it. NaN (null in JSON)
    /// for samples stored before silc recorded it.
    pub force_error_n: [f64; AXES],
}

/// [`TrialSample`] as its named columns, to read the serialised form.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SampleRow {
    t_s: f64,
    s_m: f64,
    speed_m_s: f64,
    x_m: f64,
    #[serde(default)]
    x2_m: f64,
    v_m_s: f64,
    #[serde(default)]
    v2_m_s: f64,
    f_n: f64,
    #[serde(default)]
    f2_n: f64,
    reference_m: f64,
    #[serde(default)]
    reference2_m: f64,
    /// Absent or null: not recorded (NaN).
    #[serde(default)]
    ef_n: Option<f64>,
    #[serde(default)]
    ef2_n: Option<f64>,
}

impl From<SampleRow> for TrialSample {
    fn from(r: SampleRow) -> Self {
        Self::from_array([
            r.t_s,
            r.s_m,
            r.speed_m_s,
            r.x_m,
            r.x2_m,
            r.v_m_s,
            r.v2_m_s,
            r.f_n,
            r.f2_n,
            r.reference_m,
            r.reference2_m,
            r.ef_n.unwrap_or(f64::NAN),
            r.ef2_n.unwrap_or(f64::NAN),
        ])
    }
}

impl Serialize for TrialSample {
    /// One field per name of [`TrialSample::COLUMNS`].
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut row = serializer.serialize_struct("TrialSample", Self::FIELDS)?;
        for (name, value) in Self::COLUMNS.iter().zip(self.to_array()) {
            row.serialize_field(name, &value)?;
        }
        row.end()
    }
}

impl TrialSample {
    /// The number of fields.
    pub const FIELDS: usize = 13;

    /// The number of fields stored before the force error as acted on
    /// (`ef_n`, `ef2_n`) was: such a sample is a prefix of today's.
    pub const FIELDS_BEFORE_EF: usize = 11;

    /// The fields' names in storage order, with their units: the JSON keys
    /// of a sample, the columns of the samples route and of its CSV. New
    /// fields are appended, so a sample stored earlier is a prefix.
    pub const COLUMNS: [&'static str; Self::FIELDS] = [
        "t_s",
        "s_m",
        "speed_m_s",
        "x_m",
        "x2_m",
        "v_m_s",
        "v2_m_s",
        "f_n",
        "f2_n",
        "reference_m",
        "reference2_m",
        "ef_n",
        "ef2_n",
    ];

    /// The fields in the order of [`COLUMNS`](Self::COLUMNS).
    pub fn to_array(&self) -> [f64; Self::FIELDS] {
        [
            self.t_s,
            self.s_m,
            self.speed_m_s,
            self.position_m[0],
            self.position_m[1],
            self.velocity_m_s[0],
            self.velocity_m_s[1],
            self.force_n[0],
            self.force_n[1],
            self.reference_m[0],
            self.reference_m[1],
            self.force_error_n[0],
            self.force_error_n[1],
        ]
    }

    /// The inverse of [`to_array`](Self::to_array).
    pub fn from_array(v: [f64; Self::FIELDS]) -> Self {
        Self {
            t_s: v[0],
            s_m: v[1],
            speed_m_s: v[2],
            position_m: [v[3], v[4]],
            velocity_m_s: [v[5], v[6]],
            force_n: [v[7], v[8]],
            reference_m: [v[9], v[10]],
            force_error_n: [v[11], v[12]],
        }
    }

    /// Whether every field is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serialises_with_the_column_names() {
        let s = TrialSample::from_array(std::array::from_fn(|k| k as f64 + 0.5));
        let json = serde_json::to_value(s).unwrap();
        let keys: Vec<_> = json.as_object().unwrap().keys().cloned().collect();
        let mut expected: Vec<_> = TrialSample::COLUMNS.iter().map(|c| c.to_string()).collect();
        expected.sort();
        let mut got = keys.clone();
        got.sort();
        assert_eq!(got, expected);
        for (k, name) in TrialSample::COLUMNS.iter().enumerate() {
            assert_eq!(json[name], k as f64 + 0.5, "{name}");
        }
        let back: TrialSample = serde_json::from_value(json).unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn a_sample_without_the_acted_force_error_reads_as_unknown() {
        let mut json =
            serde_json::to_value(TrialSample::from_array([1.0; TrialSample::FIELDS])).unwrap();
        json.as_object_mut().unwrap().remove("ef_n");
        json["ef2_n"] = serde_json::Value::Null;
        let back: TrialSample = serde_json::from_value(json).unwrap();
        assert!(back.force_error_n.iter().all(|e| e.is_nan()));
        assert_eq!(back.force_n, [1.0; 2]);
    }
}
