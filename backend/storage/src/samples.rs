//! Samples as stored: batches of packed little-endian `f64`s, the fields of
//! each sample in the order of [`TrialSample::COLUMNS`]. The one place that
//! packs and unpacks them.

use silc_learner::TrialSample;

use crate::{Result, Storage, StorageError};

/// The bytes of one stored sample.
pub const SAMPLE_BYTES: usize = TrialSample::FIELDS * 8;

/// Appends `samples`, packed, to `out`.
pub fn pack(samples: &[TrialSample], out: &mut Vec<u8>) {
    out.reserve(samples.len() * SAMPLE_BYTES);
    for s in samples {
        for v in s.to_array() {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
}

/// The bytes of one sample stored before the force error as acted on was
/// (its first [`TrialSample::FIELDS_BEFORE_EF`] fields).
const SAMPLE_BYTES_BEFORE_EF: usize = TrialSample::FIELDS_BEFORE_EF * 8;

/// Unpacks a batch of `count` samples, appending them to `out`. A batch
/// stored before `ef_n` was reads with it unknown (NaN).
///
/// # Errors
/// `data` is not `count` samples long.
pub fn unpack(trial_id: i64, count: i64, data: &[u8], out: &mut Vec<TrialSample>) -> Result<()> {
    let count = usize::try_from(count).unwrap_or(usize::MAX);
    let stride = if data.len() == count.saturating_mul(SAMPLE_BYTES) {
        SAMPLE_BYTES
    } else if data.len() == count.saturating_mul(SAMPLE_BYTES_BEFORE_EF) {
        SAMPLE_BYTES_BEFORE_EF
    } else {
        return Err(StorageError::Corrupt { trial_id });
    };
    for chunk in data.chunks_exact(stride) {
        let mut v = [f64::NAN; TrialSample::FIELDS];
        for (k, b) in chunk.chunks_exact(8).enumerate() {
            v[k] = f64::from_le_bytes(b.try_into().expect("8 bytes"));
        }
        out.push(TrialSample::from_array(v));
    }
    Ok(())
}

impl Storage {
    /// Appends a batch of samples (`first_seq` is the index of its first
    /// sample in the trial), committed before it returns; only to a trial
    /// still running. The same batch again (a retry whose first commit's
    /// answer was lost) is stored once.
    ///
    /// # Errors
    /// A database error; `Conflict` (`trial_not_running`) where the trial
    /// is no longer running — another server took its robot over and
    /// interrupted it, its samples kept up to then — and nothing is stored.
    pub async fn append_samples(
        &self,
        trial_id: i64,
        first_seq: i64,
        samples: &[TrialSample],
    ) -> Result<()> {
        crate::on!(self, pool => {
            let mut data = Vec::new();
            pack(samples, &mut data);
            let mut tx = crate::Begin::write(pool).await?;
            // The trial's row locked while it runs (PostgreSQL: a takeover
            // that interrupts it waits for this batch, or this batch sees
            // it interrupted; SQLite: the write transaction is the lock).
            let running = sqlx::query("UPDATE trials SET status = status WHERE id = $1 AND status = 'running'")
                .bind(trial_id)
                .execute(&mut *tx)
                .await?
                .rows_affected()
                == 1;
            if !running {
                let status: Option<(String,)> = sqlx::query_as("SELECT status FROM trials WHERE id = $1")
                    .bind(trial_id)
                    .fetch_optional(&mut *tx)
                    .await?;
                return Err(match status {
                    Some((s,)) => StorageError::Conflict {
                        code: "trial_not_running",
                        message: format!(
                            "trial {trial_id} is {s}: its samples after that are not stored"
                        ),
                    },
                    None => crate::not_found("trial", trial_id),
                });
            }
            sqlx::query(
                "INSERT INTO sample_batches (trial_id, first_seq, count, data) VALUES ($1, $2, $3, $4)
                 ON CONFLICT (trial_id, first_seq) DO NOTHING",
            )
            .bind(trial_id)
            .bind(first_seq)
            .bind(samples.len() as i64)
            .bind(data)
            .execute(&mut *tx)
            .await?;
            tx.commit().await?;
            Ok(())
        })
    }

    /// Appends many samples in batches of `batch` in one transaction (an
    /// import, or a benchmark of the store).
    ///
    /// # Errors
    /// A database error (nothing is stored).
    pub async fn append_all_samples(
        &self,
        trial_id: i64,
        samples: &[TrialSample],
        batch: usize,
    ) -> Result<()> {
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            let mut data = Vec::new();
            for (k, chunk) in samples.chunks(batch.max(1)).enumerate() {
                data.clear();
                pack(chunk, &mut data);
                sqlx::query(
                    "INSERT INTO sample_batches (trial_id, first_seq, count, data) VALUES ($1, $2, $3, $4)",
                )
                .bind(trial_id)
                .bind((k * batch.max(1)) as i64)
                .bind(chunk.len() as i64)
                .bind(&data[..])
                .execute(&mut *tx)
                .await?;
            }
            tx.commit().await?;
            Ok(())
        })
    }

    /// The samples of a trial stored from sample `from_seq` on (whole
    /// batches, in order), and the index after the last of them: what a
    /// server watching another server's trial reads as it runs.
    ///
    /// # Errors
    /// A database error, a corrupt batch.
    pub async fn samples_from(
        &self,
        trial_id: i64,
        from_seq: i64,
    ) -> Result<(Vec<TrialSample>, i64)> {
        crate::on!(self, pool => {
            let rows: Vec<(i64, i64, Vec<u8>)> = sqlx::query_as(
                "SELECT first_seq, count, data FROM sample_batches
                 WHERE trial_id = $1 AND first_seq >= $2 ORDER BY first_seq",
            )
            .bind(trial_id)
            .bind(from_seq)
            .fetch_all(pool)
            .await?;
            let mut out = Vec::new();
            let mut next = from_seq;
            for (first, count, data) in rows {
                unpack(trial_id, count, &data, &mut out)?;
                next = next.max(first + count);
            }
            Ok((out, next))
        })
    }

    /// The index after a trial's last stored sample (0: none yet).
    ///
    /// # Errors
    /// A database error.
    pub async fn samples_end(&self, trial_id: i64) -> Result<i64> {
        crate::on!(self, pool => {
            let (end,): (i64,) = sqlx::query_as(
                "SELECT CAST(COALESCE(MAX(first_seq + count), 0) AS BIGINT) FROM sample_batches WHERE trial_id = $1",
            )
            .bind(trial_id)
            .fetch_one(pool)
            .await?;
            Ok(end)
        })
    }

    /// Every sample of a trial, in order.
    ///
    /// # Errors
    /// A database error, a corrupt batch.
    pub async fn samples(&self, trial_id: i64) -> Result<Vec<TrialSample>> {
        crate::on!(self, pool => {
            let rows: Vec<(i64, Vec<u8>)> = sqlx::query_as(
                "SELECT count, data FROM sample_batches WHERE trial_id = $1 ORDER BY first_seq",
            )
            .bind(trial_id)
            .fetch_all(pool)
            .await?;
            let total: i64 = rows.iter().map(|r| r.0).sum();
            let mut out = Vec::with_capacity(usize::try_from(total).unwrap_or(0));
            for (count, data) in rows {
                unpack(trial_id, count, &data, &mut out)?;
            }
            Ok(out)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packing_round_trips_bit_for_bit() {
        let samples: Vec<TrialSample> = (0..5)
            .map(|k| TrialSample::from_array(std::array::from_fn(|i| (k * 11 + i) as f64 * 0.1)))
            .collect();
        let mut data = Vec::new();
        pack(&samples, &mut data);
        assert_eq!(data.len(), 5 * SAMPLE_BYTES);
        let mut back = Vec::new();
        unpack(1, 5, &data, &mut back).unwrap();
        assert_eq!(back, samples);
        assert!(matches!(
            unpack(1, 6, &data, &mut back),
            Err(StorageError::Corrupt { trial_id: 1 })
        ));
    }

    #[test]
    fn a_batch_stored_before_ef_reads_with_it_unknown() {
        let mut data = Vec::new();
        for k in 0..2 * TrialSample::FIELDS_BEFORE_EF {
            data.extend_from_slice(&(k as f64).to_le_bytes());
        }
        let mut out = Vec::new();
        unpack(1, 2, &data, &mut out).unwrap();
        assert_eq!(out.len(), 2);
        assert_eq!(out[1].t_s, TrialSample::FIELDS_BEFORE_EF as f64);
        assert_eq!(
            out[1].reference_m[1],
            2.0 * TrialSample::FIELDS_BEFORE_EF as f64 - 1.0
        );
        assert!(out[1].force_error_n.iter().all(|e| e.is_nan()));
        // Neither length: corrupt.
        assert!(unpack(1, 3, &data, &mut Vec::new()).is_err());
    }
}
